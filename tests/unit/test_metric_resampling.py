"""The numpy side of curve comparison: smoothing, the grid over the whole range, interpolation
(the statistics over the runs are tests/unit/test_bands.py)."""

import numpy as np

from backend.services.compare import ema, resample, whole_grid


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


def test_whole_grid_spans_every_curve_not_only_their_overlap() -> None:
    curves = [(np.array([0.0, 100.0]), np.zeros(2)), (np.array([20.0, 50.0, 80.0]), np.zeros(3))]
    np.testing.assert_allclose(whole_grid(curves, 11), np.linspace(0, 100, 11))
    apart = [(np.array([0.0, 1.0]), np.zeros(2)), (np.array([2.0, 3.0]), np.zeros(2))]
    np.testing.assert_allclose(whole_grid(apart, 4), [0.0, 1.0, 2.0, 3.0])


def test_whole_grid_empty_without_points_and_single_point_for_one_x() -> None:
    assert len(whole_grid([], 10)) == 0
    assert len(whole_grid([(np.empty(0), np.empty(0))], 10)) == 0
    one = [(np.array([5.0]), np.zeros(1)), (np.empty(0), np.empty(0))]
    np.testing.assert_array_equal(whole_grid(one, 10), [5.0])


def test_resample_is_nan_outside_the_curves_own_range() -> None:
    x, y = np.array([10.0, 20.0]), np.array([1.0, 3.0])
    got = resample(x, y, np.array([0.0, 10.0, 15.0, 20.0, 30.0]))
    np.testing.assert_array_equal(np.isnan(got), [True, False, False, False, True])
    np.testing.assert_allclose(got[1:4], [1.0, 2.0, 3.0])
    assert np.isnan(resample(np.empty(0), np.empty(0), np.array([1.0]))).all()


def test_resample_is_exact_for_piecewise_linear_curves() -> None:
    x = np.array([0.0, 10.0, 40.0])
    y = np.array([0.0, 20.0, 50.0])  # slope 2, then slope 1
    np.testing.assert_allclose(resample(x, y, np.array([0.0, 5.0, 10.0, 25.0, 40.0])),
                               [0.0, 10.0, 20.0, 35.0, 50.0])  # fmt: skip
