"""Comparing runs and seed groups: each run's curve resampled on a common grid, with a band per
selection; apart from reading series because it pools runs (the statistics are in bands.py).

Comparison resamples each run's downsampled curve on a grid over the whole range the runs of a
selection cover, by linear interpolation inside each run's own range, and gives at each grid point
the centre and interval of the runs that reach it (``backend/services/bands.py``: 95% t interval,
standard error, standard deviation, min-max, or the IQM with a stratified bootstrap interval), with
their count: a band narrows and ends where runs end, and a group is never cut to its shortest run.
"""

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Run, RunGroup
from backend.schemas.metrics import Axis, BandKind
from backend.services.bands import band, summary
from backend.services.metrics import DEFAULT_MAX_POINTS, Series, downsample

DEFAULT_GRID = 200
MAX_GRID = 2000
MAX_SELECTIONS = 50


class NotFoundError(LookupError):
    def __init__(self, kind: str, ident: int) -> None:
        super().__init__(f"{kind} {ident} not found")
        self.kind = kind


def ema(values: np.ndarray, weight: float) -> np.ndarray:
    """TensorBoard's smoothing: s_t = w s_(t-1) + (1 - w) x_t, debiased so that the first points
    are not pulled towards zero. ``weight`` 0 returns the values unchanged."""
    if weight <= 0 or len(values) == 0:
        return values
    smoothed = np.empty(len(values), dtype=np.float64)
    last = 0.0
    for i, value in enumerate(values):
        last = weight * last + (1 - weight) * value
        smoothed[i] = last / (1 - weight ** (i + 1))
    return smoothed


def whole_grid(curves: list[tuple[np.ndarray, np.ndarray]], points: int) -> np.ndarray:
    """``points`` evenly spaced x values from the first x of any curve to the last x of any: the
    whole range, not the part every curve covers. Empty without a point."""
    curves = [(x, y) for x, y in curves if len(x)]
    if not curves:
        return np.empty(0)
    start = min(float(x[0]) for x, _ in curves)
    stop = max(float(x[-1]) for x, _ in curves)
    if start == stop:
        return np.array([start])
    return np.linspace(start, stop, points)


def resample(x: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of one curve at the grid's x values; NaN outside the curve's own
    range (before its first point, after its last), where the run says nothing."""
    if len(x) == 0:
        return np.full(len(grid), np.nan)
    # Rounding must not end a run early: two runs that stop 9.9 s after their start can differ
    # in the last bit once their start times are subtracted.
    slack = 1e-9 * (x[-1] - x[0]) + 1e-12 * max(abs(x[0]), abs(x[-1]))
    inside = (grid >= x[0] - slack) & (grid <= x[-1] + slack)
    return np.where(inside, np.interp(grid, x, y), np.nan)


# Run columns that count as config fields for grouping and for "where the runs differ", beside
# the run's stored config (what it was launched with).
RUN_FIELDS = ("task", "method", "llm_model", "prompt_version_id", "scheduler", "group_id")


@dataclass(frozen=True)
class RunInfo:
    id: int
    name: str
    seed: int
    status: str
    config: dict[str, Any]  # the launch config with RUN_FIELDS, for grouping and diffs

    @classmethod
    def of(cls, run: Run) -> "RunInfo":
        fields = {name: getattr(run, name) for name in RUN_FIELDS}
        config = {k: v for k, v in {**run.config, **fields}.items() if not k.startswith("_")}
        return cls(run.id, run.name, run.seed, run.status, config)


@dataclass(frozen=True)
class Selection:
    """What one compared curve is made of: a single run, the runs of a group, or the selected
    runs that share the values of the grouping fields."""

    label: str
    runs: list[RunInfo]

    @property
    def run_ids(self) -> list[int]:
        return [run.id for run in self.runs]


@dataclass(frozen=True)
class Stat:
    value: float
    lo: float
    hi: float


@dataclass(frozen=True)
class RunCurve:
    """One run of a band on the band's grid (NaN outside its range), with its final and best
    values (of the curve as drawn: smoothed when smoothing is on)."""

    run: RunInfo
    stored: int
    y: np.ndarray
    x_last: float | None
    final: float | None
    best: float | None


@dataclass(frozen=True)
class Band:
    label: str
    run_ids: list[int]
    n: int
    x: np.ndarray
    centre: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    count: np.ndarray
    final: Stat | None
    best: Stat | None
    runs: list[RunCurve]
    stored: int


def resolve(
    session: Session, run_ids: list[int], group_ids: list[int], by: list[str] | None = None
) -> list[Selection]:
    """One selection per requested run and per requested group; with ``by`` (config fields),
    every selected run pooled once and split by its values of those fields, whatever launch it
    came from. NotFoundError for an unknown id."""
    selections = []
    for run_id in run_ids:
        run = session.get(Run, run_id)
        if run is None:
            raise NotFoundError("run", run_id)
        selections.append(Selection(f"{run.name} (run {run.id})", [RunInfo.of(run)]))
    for group_id in group_ids:
        group = session.get(RunGroup, group_id)
        if group is None:
            raise NotFoundError("group", group_id)
        runs = session.scalars(
            select(Run).where(Run.group_id == group_id).order_by(Run.seed, Run.id)
        )
        selections.append(
            Selection(f"{group.name} (group {group.id})", [RunInfo.of(r) for r in runs])
        )
    if not by:
        return selections
    pooled = {run.id: run for s in selections for run in s.runs}
    split: dict[str, list[RunInfo]] = {}
    for info in sorted(pooled.values(), key=lambda r: (r.seed, r.id)):
        label = " · ".join(f"{field}={_text(info.config.get(field))}" for field in by)
        split.setdefault(label, []).append(info)
    return [Selection(label, runs) for label, runs in sorted(split.items())]


def _text(value: object) -> str:
    return "—" if value is None else str(value)


def differing_fields(runs: list[RunInfo]) -> list[str]:
    """The config fields in which the runs differ (a field some runs lack counts), sorted; the
    seed is left out: it differs within every seed group."""
    fields = sorted({field for run in runs for field in run.config} - {"seed", "seeds"})
    return [field for field in fields if len({repr(run.config.get(field)) for run in runs}) > 1]


def _curve(series: Series, axis: Axis, smooth: float) -> tuple[np.ndarray, np.ndarray]:
    if axis == "env_step":
        x = series.env_step.astype(np.float64)
    else:
        # compare() reads the series with their wall times for either time axis.
        assert series.wall_time is not None
        x = series.wall_time
        # A series without a point has no first wall time, and no x to shift.
        if axis == "relative_time" and series.first_wall_time is not None:
            x = x - series.first_wall_time
    # Buckets of equal mean wall time would make the curve a vertical jump; keep x increasing.
    order = np.argsort(x, kind="stable")
    return x[order], ema(series.value[order], smooth)


def _run_curve(
    run: RunInfo, series: Series, curve: tuple[np.ndarray, np.ndarray], grid: np.ndarray,
    best: Literal["max", "min"],
) -> RunCurve:  # fmt: skip
    x, y = curve
    finite = y[np.isfinite(y)]
    if len(finite) == 0 or len(grid) == 0:
        return RunCurve(run, series.stored, resample(x, y, grid), None, None, None)
    top = finite.max() if best == "max" else finite.min()
    return RunCurve(
        run, series.stored, resample(x, y, grid), float(x[-1]), float(finite[-1]), float(top)
    )


def compare(
    session: Session,
    key: str,
    selections: list[Selection],
    grid: int = DEFAULT_GRID,
    axis: Axis = "env_step",
    smooth: float = 0.0,
    kind: BandKind = "ci95",
    best: Literal["max", "min"] = "max",
) -> list[Band]:
    """Per selection: its runs' curves of ``key`` on a grid over the whole range they cover,
    and at each grid point the centre and interval of the runs that reach it (``count``). Runs
    without a point of ``key`` are left out of the statistics (``n`` counts the others)."""
    cache: dict[int, Series] = {}
    # Each run's curve only feeds an interpolation at ``grid`` points: 4 buckets per grid step
    # (800 at least, so that runs of up to RAW_FACTOR x 800 points stay exact) keep its shape
    # and read a quarter of the rollup rows that a full-resolution curve would.
    max_points = min(DEFAULT_MAX_POINTS, max(4 * grid, 800))
    bands = []
    for selection in selections:
        for run in selection.runs:
            if run.id not in cache:
                cache[run.id] = downsample(
                    session, run.id, key, max_points, with_wall_time=axis != "env_step"
                )
        # Runs without a point stay listed (a seed that crashed before reporting is visible)
        # with an all-NaN curve, which no statistic counts.
        used = [run for run in selection.runs if cache[run.id].stored]
        curves = [_curve(cache[run.id], axis, smooth) for run in selection.runs]
        x = whole_grid(curves, grid)
        runs = [
            _run_curve(run, cache[run.id], curve, x, best)
            for run, curve in zip(selection.runs, curves, strict=True)
        ]
        strata = np.array([str(run.config.get("task")) for run in selection.runs], dtype=object)
        if runs:
            centre, lo, hi, count = band(np.vstack([r.y for r in runs]), kind, strata)
        else:
            centre = lo = hi = np.empty(0)
            count = np.empty(0, dtype=np.int64)
        bands.append(
            Band(
                label=selection.label,
                run_ids=selection.run_ids,
                n=len(used),
                x=x,
                centre=centre,
                lo=lo,
                hi=hi,
                count=count,
                final=_stat([r.final for r in runs], kind, strata),
                best=_stat([r.best for r in runs], kind, strata),
                runs=runs,
                stored=sum(cache[run.id].stored for run in used),
            )  # fmt: skip
        )
    return bands


def _stat(values: list[float | None], kind: BandKind, strata: np.ndarray) -> Stat | None:
    """The band statistic over one value per run (each run's final or best value)."""
    if not values:
        return None
    samples = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
    return Stat(*summary(samples, kind, strata))
