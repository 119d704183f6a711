"""The statistics of compared curves against hand-computed values: the t interval, standard error,
standard deviation, min-max, the interquartile mean and its stratified bootstrap, over the runs
present at each point (runs of unequal length)."""

import math

import numpy as np
import pytest

from backend.services.bands import BOOTSTRAP_REPS, band, iqm, summary, t_critical

NAN = np.nan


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


# Three runs of unequal length: run 0 has 2 points, run 1 three, run 2 one (NaN: ended).
UNEQUAL = np.array([[1.0, 2.0, NAN], [3.0, 4.0, 5.0], [5.0, NAN, NAN]])


def test_every_band_counts_the_runs_present_at_each_point() -> None:
    for kind in ("ci95", "se", "sd", "minmax", "iqm"):
        centre, _, _, count = band(UNEQUAL, kind)  # type: ignore[arg-type]
        np.testing.assert_array_equal(count, [3, 2, 1])
        # Column 0: (1+3+5)/3 = 3; column 1: (2+4)/2 = 3; column 2: the one run left, 5.
        np.testing.assert_allclose(centre, [3.0, 3.0, 5.0])


def test_t_interval_standard_error_and_deviation_by_hand() -> None:
    # Column 0: s = sqrt(((1-3)^2 + 0 + (5-3)^2) / 2) = 2; column 1: s = sqrt((1 + 1) / 1) = sqrt 2.
    s = np.array([2.0, math.sqrt(2.0)])
    n = np.array([3.0, 2.0])
    _, lo, hi, _ = band(UNEQUAL, "sd")
    np.testing.assert_allclose(hi[:2] - 3.0, s)
    np.testing.assert_allclose(3.0 - lo[:2], s)
    _, lo, hi, _ = band(UNEQUAL, "se")
    np.testing.assert_allclose(hi[:2] - 3.0, s / np.sqrt(n))
    _, lo, hi, _ = band(UNEQUAL, "ci95")
    # t(0.975, 2) = 4.302653 and t(0.975, 1) = 12.706205, by the table.
    np.testing.assert_allclose(hi[:2] - 3.0, [4.302653 * 2 / math.sqrt(3), 12.706205 * 1.0],
                               rtol=1e-6)  # fmt: skip
    # One run left: an interval of the mean is undefined there, not zero-wide.
    for kind in ("ci95", "se", "sd"):
        _, lo, hi, _ = band(UNEQUAL, kind)  # type: ignore[arg-type]
        assert np.isnan(lo[2]) and np.isnan(hi[2])


def test_minmax_is_the_extreme_runs_present() -> None:
    _, lo, hi, _ = band(UNEQUAL, "minmax")
    np.testing.assert_array_equal(lo, [1.0, 2.0, 5.0])
    np.testing.assert_array_equal(hi, [5.0, 4.0, 5.0])


def test_a_point_no_run_reaches_is_nan_with_count_zero() -> None:
    centre, lo, hi, count = band(np.array([[1.0, NAN], [2.0, NAN]]), "ci95")
    assert count.tolist() == [2, 0] and np.isnan([centre[1], lo[1], hi[1]]).all()
    centre, lo, hi, count = band(np.array([[1.0, NAN], [2.0, NAN]]), "iqm")
    assert count.tolist() == [2, 0] and np.isnan([centre[1], lo[1], hi[1]]).all()


def test_ci95_covers_the_true_mean_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(0)
    # 4000 independent groups of 5 seeds, as columns: a 95% interval misses about 200 of them.
    _, lo, hi, _ = band(rng.normal(3.0, 2.0, size=(5, 4000)), "ci95")
    coverage = np.mean((lo <= 3.0) & (hi >= 3.0))
    assert 0.935 <= coverage <= 0.965


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    # n = 8: two cut from each end, mean of 3, 4, 5, 6.
    assert iqm(np.array([8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0])) == 4.5
    # n = 5: one cut from each end (floor(5/4) = 1), mean of the middle three; the outlier is out.
    assert iqm(np.array([100.0, 1.0, 3.0, 2.0, 4.0])) == pytest.approx(3.0)
    # n < 4 cuts nothing: the mean.
    assert iqm(np.array([1.0, 2.0, 6.0])) == 3.0
    np.testing.assert_allclose(iqm(np.array([[1.0, 2, 3, 4], [10, 20, 30, 1000]])), [2.5, 25.0])


def test_iqm_bootstrap_of_two_runs_by_hand() -> None:
    # Runs 0 and 1, one stratum: a resample of two is {0,0}, {0,1} or {1,1} with probabilities
    # 1/4, 1/2, 1/4, so its mean is 0, 0.5 or 1; the 2.5% and 97.5% percentiles are 0 and 1.
    centre, lo, hi, count = band(np.array([[0.0], [1.0]]), "iqm")
    assert (centre[0], lo[0], hi[0], count[0]) == (0.5, 0.0, 1.0, 2)


def test_iqm_bootstrap_resamples_within_each_stratum() -> None:
    # One run per task: a stratified resample always draws each task's only run, so every
    # resample is the data itself and the interval has no width. Unstratified, it would.
    samples = np.array([[0.0, 10.0], [1.0, 30.0]])
    centre, lo, hi, _ = band(samples, "iqm", np.array(["score", "gold"], dtype=object))
    np.testing.assert_allclose(centre, [0.5, 20.0])
    np.testing.assert_allclose(lo, centre)
    np.testing.assert_allclose(hi, centre)
    _, lo, hi, _ = band(samples, "iqm")
    np.testing.assert_allclose(lo, [0.0, 10.0])
    np.testing.assert_allclose(hi, [1.0, 30.0])


def test_iqm_bootstrap_interval_matches_a_direct_bootstrap() -> None:
    # The one-stratum fast path against resampling runs directly: 8 runs, the same number of
    # resamples, so both percentiles agree to within the Monte Carlo error.
    rng = np.random.default_rng(7)
    runs = rng.normal(0.0, 1.0, size=8)
    _, lo, hi, _ = band(runs.reshape(-1, 1), "iqm")
    draws = rng.integers(0, 8, size=(20 * BOOTSTRAP_REPS, 8))
    direct = np.percentile(iqm(runs[draws]), (2.5, 97.5))
    assert lo[0] == pytest.approx(direct[0], abs=0.1)
    assert hi[0] == pytest.approx(direct[1], abs=0.1)
    assert lo[0] < iqm(runs) < hi[0]


def test_iqm_bootstrap_is_the_same_on_every_request_and_for_unequal_runs() -> None:
    rng = np.random.default_rng(3)
    samples = rng.normal(size=(6, 50))
    samples[4:, 30:] = NAN  # two runs end at point 30
    first = band(samples, "iqm")
    second = band(samples, "iqm")
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    centre, lo, hi, count = first
    assert count[:30].tolist() == [6] * 30 and count[30:].tolist() == [4] * 20
    np.testing.assert_allclose(centre[30:], iqm(samples[:4, 30:].T))
    assert np.all(lo <= centre) and np.all(centre <= hi)


def test_summary_of_one_value_per_run() -> None:
    assert summary(np.array([1.0, 3.0, 5.0]), "minmax") == (3.0, 1.0, 5.0)
    value, lo, hi = summary(np.array([1.0, 3.0, NAN]), "sd")  # the run without a value is out
    assert (value, lo, hi) == pytest.approx((2.0, 2.0 - math.sqrt(2), 2.0 + math.sqrt(2)))
