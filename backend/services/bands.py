"""The statistics of compared curves: a centre and an interval over the runs present at each x.

Samples are a (runs x points) array with NaN where a run has no value (it ended, or had not
started): every statistic is taken over the runs present at that point, and ``count`` says how
many there were. Bands:

- ``ci95``: the mean and its 95% Student-t interval, t(0.975, n-1) s / sqrt(n);
- ``se``: the mean +- one standard error, s / sqrt(n);
- ``sd``: the mean +- one sample standard deviation s (ddof 1);
- ``minmax``: the mean between the smallest and largest run;
- ``iqm``: the interquartile mean (the mean of the middle 50% of runs, scipy's ``trim_mean`` at
  0.25, as rliable computes it) with a 95% percentile interval from a stratified bootstrap: runs
  are drawn with replacement within each stratum (the task), so that every resample keeps the
  selection's mix of tasks (Agarwal et al. 2021, "Deep RL at the edge of the statistical
  precipice").

An interval that needs two runs (ci95, se, sd) is NaN where only one is present; min-max and the
bootstrap of one run have zero width. The bootstrap draws from a fixed seed: the same request
gives the same band.
"""

import numpy as np

from backend.schemas.metrics import BandKind

BOOTSTRAP_REPS = 2000
BOOTSTRAP_SEED = 0
# Resampled values held at once by the bootstrap (reps x runs x points), ~16 MB of float64.
_BOOTSTRAP_CHUNK = 2_000_000

# Two-sided 95% quantiles of Student's t, t(0.975, df) for df = 1..30. Beyond 30 the Cornish-Fisher
# expansion below is accurate to better than 1e-6 (scipy is not a dependency of the backend).
_T975 = (
    12.706204736, 4.302652730, 3.182446305, 2.776445105, 2.570581836, 2.446911849, 2.364624251,
    2.306004135, 2.262157163, 2.228138852, 2.200985160, 2.178812830, 2.160368656, 2.144786688,
    2.131449546, 2.119905299, 2.109815578, 2.100922040, 2.093024054, 2.085963447, 2.079613845,
    2.073873068, 2.068657610, 2.063898562, 2.059538553, 2.055529439, 2.051830516, 2.048407142,
    2.045229642, 2.042272456,
)  # fmt: skip
_Z975 = 1.959963984540054


def t_critical(df: int) -> float:
    """t(0.975, df): the half-width factor of a two-sided 95% interval."""
    if df < 1:
        raise ValueError("a confidence interval needs at least two samples")
    if df <= len(_T975):
        return _T975[df - 1]
    z = _Z975
    g1 = (z**3 + z) / 4
    g2 = (5 * z**5 + 16 * z**3 + 3 * z) / 96
    g3 = (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384
    g4 = (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / 92160
    return z + g1 / df + g2 / df**2 + g3 / df**3 + g4 / df**4


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """The interquartile mean along ``axis`` (no NaN): floor(n/4) values cut from each end, the
    mean of the rest (n < 4 cuts nothing), as ``scipy.stats.trim_mean(values, 0.25)``."""
    n = values.shape[axis]
    cut = n // 4
    if cut == 0:
        return values.mean(axis=axis)
    ordered = np.sort(values, axis=axis)
    return np.take(ordered, range(cut, n - cut), axis=axis).mean(axis=axis)


def band(
    samples: np.ndarray, kind: BandKind = "ci95", strata: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(centre, lo, hi, count) per column of ``samples`` (runs x points, NaN = absent).
    ``strata`` (one label per run) only matters to ``iqm``; left out, the runs are one stratum.
    The centre is the mean, or the IQM for ``iqm``; NaN where no run is present."""
    present = ~np.isnan(samples)
    count = present.sum(axis=0)
    if kind == "iqm":
        centre, lo, hi = _iqm_bootstrap(samples, present, strata)
        return centre, lo, hi, count
    with np.errstate(invalid="ignore", divide="ignore"):
        total = np.where(present, samples, 0.0).sum(axis=0)
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        if kind == "minmax":
            lo = np.where(count > 0, np.where(present, samples, np.inf).min(axis=0), np.nan)
            hi = np.where(count > 0, np.where(present, samples, -np.inf).max(axis=0), np.nan)
            return mean, lo, hi, count
        squares = np.where(present, (samples - mean) ** 2, 0.0).sum(axis=0)
        sd = np.where(count > 1, np.sqrt(squares / np.maximum(count - 1, 1)), np.nan)
        if kind == "sd":
            half = sd
        elif kind == "se":
            half = sd / np.sqrt(count)
        else:
            factor = np.array([t_critical(c - 1) if c > 1 else np.nan for c in count.tolist()])
            half = factor * sd / np.sqrt(count)
    return mean, mean - half, mean + half, count


def _iqm_bootstrap(
    samples: np.ndarray, present: np.ndarray, strata: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    runs, points = samples.shape
    labels = (
        np.zeros(runs, dtype=np.int64)
        if strata is None
        else np.unique(strata, return_inverse=True)[1]
    )
    centre, lo, hi = (np.full(points, np.nan) for _ in range(3))
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    # Points where the same runs are present share their resampled run indices: runs of unequal
    # length give a few such patterns (one per run end), not one per point.
    patterns, which = np.unique(present.T, axis=0, return_inverse=True)
    for p, pattern in enumerate(patterns):
        members = np.flatnonzero(pattern)
        if len(members) == 0:
            continue
        columns = np.flatnonzero(which.reshape(-1) == p)
        # Points x runs, so that every sort below runs along the last, contiguous axis.
        values = np.ascontiguousarray(samples[np.ix_(members, columns)].T)
        centre[columns] = iqm(values)
        stats = _bootstrap_iqms(rng, values, labels[members])  # points x reps
        lo[columns], hi[columns] = np.percentile(stats, (2.5, 97.5), axis=1)
    return centre, lo, hi


def _bootstrap_iqms(rng: np.random.Generator, values: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """The IQM of BOOTSTRAP_REPS stratified resamples of the runs (columns of ``values``, points
    x runs), per point: points x reps."""
    points, runs = values.shape
    cut = runs // 4
    if len(np.unique(labels)) == 1:
        # One stratum: drawing runs uniformly is drawing ranks uniformly, at every point alike.
        # Sorted rank draws pick the sorted values directly, so each resample's IQM is a fixed
        # weighting of the point's sorted values: one matrix product instead of a sort per point.
        ranks = np.sort(rng.integers(0, runs, size=(BOOTSTRAP_REPS, runs)), axis=1)
        kept = ranks[:, cut : runs - cut]
        weights = np.zeros((BOOTSTRAP_REPS, runs))
        np.add.at(weights, (np.arange(BOOTSTRAP_REPS)[:, None], kept), 1.0 / kept.shape[1])
        return np.sort(values, axis=1) @ weights.T
    draws = _stratified_draws(rng, labels)
    stats = np.empty((points, BOOTSTRAP_REPS))
    step = max(1, _BOOTSTRAP_CHUNK // (BOOTSTRAP_REPS * runs))
    for start in range(0, points, step):
        stats[start : start + step] = iqm(values[start : start + step][:, draws])
    return stats


def _stratified_draws(rng: np.random.Generator, labels: np.ndarray) -> np.ndarray:
    """BOOTSTRAP_REPS rows of run indices (into ``labels``): each stratum's runs drawn with
    replacement as many times as it has runs."""
    draws = np.empty((BOOTSTRAP_REPS, len(labels)), dtype=np.int64)
    column = 0
    for label in np.unique(labels):
        members = np.flatnonzero(labels == label)
        picks = rng.integers(0, len(members), size=(BOOTSTRAP_REPS, len(members)))
        draws[:, column : column + len(members)] = members[picks]
        column += len(members)
    return draws


def summary(
    values: np.ndarray, kind: BandKind, strata: np.ndarray | None = None
) -> tuple[float, float, float]:
    """(centre, lo, hi) of one value per run (e.g. each run's final value), as ``band`` gives it."""
    centre, lo, hi, _ = band(values.reshape(-1, 1), kind, strata)
    return float(centre[0]), float(lo[0]), float(hi[0])
