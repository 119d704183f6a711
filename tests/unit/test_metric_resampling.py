"""The numpy side of curve comparison: smoothing, the common grid, interpolation, the 95% CI."""

import math

import numpy as np
import pytest

from backend.services.metrics import common_grid, ema, mean_ci, resample, t_critical


def test_ema_weight_zero_is_identity_and_debiased_constant_stays_constant() -> None:
    values = np.array([3.0, -1.0, 4.0])
    assert ema(values, 0.0) is values
    # Without debiasing the first points would be pulled towards 0 (0.1 * 5 = 0.5 at t=0).
    np.testing.assert_allclose(ema(np.full(50, 5.0), 0.9), np.full(50, 5.0))


def test_ema_known_values() -> None:
    smoothed = ema(np.array([0.0, 10.0]), 0.5)
    # s0 = 0; s1 = 0.5 * 0 + 0.5 * 10 = 5, debiased by 1 - 0.25.
    np.testing.assert_allclose(smoothed, [0.0, 5.0 / 0.75])


def test_ema_lags_behind_a_step() -> None:
    step = np.r_[np.zeros(10), np.ones(10)]
    smoothed = ema(step, 0.6)
    assert np.all(np.diff(smoothed) >= 0)
    assert 0 < smoothed[10] < 1 and smoothed[-1] > 0.99


def test_common_grid_is_clipped_to_the_range_every_curve_covers() -> None:
    curves = [(np.array([0.0, 100.0]), np.zeros(2)), (np.array([20.0, 50.0, 80.0]), np.zeros(3))]
    grid = common_grid(curves, 7)
    np.testing.assert_allclose(grid, np.linspace(20, 80, 7))


def test_common_grid_empty_without_overlap_and_single_point_when_touching() -> None:
    apart = [(np.array([0.0, 1.0]), np.zeros(2)), (np.array([2.0, 3.0]), np.zeros(2))]
    assert len(common_grid(apart, 10)) == 0
    assert len(common_grid([], 10)) == 0
    assert len(common_grid([(np.empty(0), np.empty(0))], 10)) == 0
    touching = [(np.array([0.0, 1.0]), np.zeros(2)), (np.array([1.0, 3.0]), np.zeros(2))]
    np.testing.assert_array_equal(common_grid(touching, 10), [1.0])


def test_resample_is_exact_for_piecewise_linear_curves() -> None:
    x = np.array([0.0, 10.0, 40.0])
    y = np.array([0.0, 20.0, 50.0])  # slope 2, then slope 1
    np.testing.assert_allclose(resample(x, y, np.array([0.0, 5.0, 10.0, 25.0, 40.0])),
                               [0.0, 10.0, 20.0, 35.0, 50.0])  # fmt: skip


@pytest.mark.parametrize(
    ("df", "expected"),
    [(1, 12.7062), (2, 4.3027), (4, 2.7764), (10, 2.2281), (30, 2.0423), (40, 2.0211),
     (60, 2.0003), (120, 1.9799), (10_000, 1.9602)],
)  # fmt: skip
def test_t_critical_matches_tables(df: int, expected: float) -> None:
    assert t_critical(df) == pytest.approx(expected, abs=1e-4)


def test_t_critical_expansion_joins_the_table() -> None:
    values = [t_critical(df) for df in range(1, 200)]
    assert all(a > b for a, b in zip(values, values[1:], strict=False))
    with pytest.raises(ValueError):
        t_critical(0)


def test_mean_ci_known_data() -> None:
    x = np.array([0.0, 1.0, 2.0])
    samples = np.vstack([x, 2 * x, 3 * x])  # mean 2x, sample std x
    mean, lo, hi = mean_ci(samples)
    half = 4.302652730 * x / math.sqrt(3)
    np.testing.assert_allclose(mean, 2 * x)
    np.testing.assert_allclose(lo, 2 * x - half)
    np.testing.assert_allclose(hi, 2 * x + half)


def test_mean_ci_single_run_has_no_width() -> None:
    mean, lo, hi = mean_ci(np.array([[1.0, 2.0, 4.0]]))
    np.testing.assert_array_equal(mean, [1.0, 2.0, 4.0])
    np.testing.assert_array_equal(lo, mean)
    np.testing.assert_array_equal(hi, mean)


def test_mean_ci_covers_the_true_mean_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(0)
    # 4000 independent groups of 5 seeds, as columns: a 95% interval misses about 200 of them.
    _, lo, hi = mean_ci(rng.normal(3.0, 2.0, size=(5, 4000)))
    coverage = np.mean((lo <= 3.0) & (hi >= 3.0))
    assert 0.935 <= coverage <= 0.965
