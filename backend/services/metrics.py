"""Metric curves: min/max-preserving downsampling in SQL, and seed groups compared on a common grid.

Downsampling is one SQL query per series: the env-step range of the series is cut into at most
``max_points`` equal buckets, ``bucket = (env_step - lo) * n / (hi - lo + 1)`` in integer
arithmetic (the same in SQLite and PostgreSQL), and each bucket returns its min, max and mean value
and its mean env step. Keeping min and max means a one-step spike survives any zoom level; the
mean at the mean step is exact for a curve that is linear within the bucket.

Comparison resamples each run's downsampled curve on a grid over the whole range the runs of a
selection cover, by linear interpolation inside each run's own range, and gives at each grid point
the centre and interval of the runs that reach it (``backend/services/bands.py``: 95% t interval,
standard error, standard deviation, min-max, or the IQM with a stratified bootstrap interval), with
their count: a band narrows and ends where runs end, and a group is never cut to its shortest run.

Long series read rollups instead of points: ingest adds every batch into ``metric_rollups``
(count, min, max and sums of the points with ``env_step >> level == bucket``, for each level of
``LEVELS``), and a series with more than ``RAW_FACTOR x max_points`` points is downsampled by the
same bucket formula over the rows of one level, the finest that has at most
``ROLLUP_FACTOR x max_points`` rows in the series' range: a few thousand rows, whatever the number
of points (min of mins, max of maxes, means weighted by the counts). Output buckets are then unions
of whole rollup rows: the same as over the points when the boundaries align, off by less than one
rollup row (a 1/``ROLLUP_FACTOR``-th of the series or less) otherwise. A series without rollups
(written outside ingest) is read from its points.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from sqlalchemy import (
    BigInteger,
    ColumnElement,
    Connection,
    Float,
    Row,
    Select,
    cast,
    func,
    select,
    text,
)
from sqlalchemy.orm import Session

from backend.db.models import Metric, MetricRollup, Run, RunGroup
from backend.schemas.metrics import Axis, BandKind
from backend.services.bands import band, summary

DEFAULT_MAX_POINTS = 2000
MAX_MAX_POINTS = 10_000
MAX_KEYS = 20
DEFAULT_GRID = 200
MAX_GRID = 2000
MAX_SELECTIONS = 50
# Rollup levels: bucket widths of 2^10 .. 2^24 env steps, 4x apart, so that some level has between
# 2 and 8 rows per output bucket for any series range up to ~2^35 steps at 2,000 points.
LEVELS = (10, 12, 14, 16, 18, 20, 22, 24)
RAW_FACTOR = 4  # a series of at most this x max_points points is read from its points (exact)
ROLLUP_FACTOR = 8  # rows of the chosen level in the range: at most this x max_points


@dataclass(frozen=True)
class Series:
    """One downsampled series; ``wall_time`` (mean per bucket) and ``first_wall_time`` are set
    only when asked for."""

    key: str
    stored: int
    env_step: np.ndarray
    value: np.ndarray
    min: np.ndarray
    max: np.ndarray
    wall_time: np.ndarray | None = None
    first_wall_time: float | None = None

    @property
    def shown(self) -> int:
        return len(self.env_step)


class NotFoundError(LookupError):
    def __init__(self, kind: str, ident: int) -> None:
        super().__init__(f"{kind} {ident} not found")
        self.kind = kind


def _floats(values: tuple[object, ...] | list[object]) -> np.ndarray:
    return np.asarray(values, dtype=np.float64)


def downsample(
    session: Session,
    run_id: int,
    key: str,
    max_points: int = DEFAULT_MAX_POINTS,
    with_wall_time: bool = False,
) -> Series:
    """The series (run_id, key) in at most ``max_points`` buckets, in one SQL query over its
    rollups or its points. A series that has no more points than that comes back whole and
    exact."""
    rollup = MetricRollup
    # The coarsest level: a handful of rows give the series' count and range.
    stored, lo, hi = session.execute(
        select(func.sum(rollup.n), func.min(rollup.step_min), func.max(rollup.step_max)).where(
            rollup.run_id == run_id, rollup.key == key, rollup.level == LEVELS[-1]
        )
    ).one()
    level = None if stored is None else rollup_level(int(stored), lo, hi, max_points)
    if level is None:
        return _from_points(session, run_id, key, max_points, with_wall_time)
    first, last = lo >> level, hi >> level
    bucket = ((rollup.bucket - first) * max_points // (last - first + 1)).label("bucket")
    rows = (
        select(
            bucket,
            rollup.n,
            rollup.step_sum,
            rollup.value_sum,
            rollup.value_min,
            rollup.value_max,
            rollup.wall_sum,
            rollup.wall_min,
        )  # fmt: skip
        .where(rollup.run_id == run_id, rollup.key == key, rollup.level == level)
        .subquery()
    )
    # A bigint: PostgreSQL's SUM of a bigint is a numeric (a Decimal per bucket in Python).
    summed = cast(func.sum(rows.c.n), BigInteger)
    count = cast(summed, Float)
    aggregates: list[ColumnElement[Any]] = [
        summed,
        func.sum(rows.c.step_sum) / count,
        func.sum(rows.c.value_sum) / count,
        func.min(rows.c.value_min),
        func.max(rows.c.value_max),
    ]
    if with_wall_time:
        aggregates += [func.sum(rows.c.wall_sum) / count, func.min(rows.c.wall_min)]
    query = select(*aggregates).group_by(rows.c.bucket).order_by(rows.c.bucket)
    return _series(key, int(stored), _rows(session, query), len(aggregates), with_wall_time)


def rollup_level(stored: int, lo: int, hi: int, max_points: int) -> int | None:
    """The level a curve of ``stored`` points over steps ``lo..hi`` reads, or None for its
    points: they are few, or no level has markedly fewer rows than there are points."""
    # Few points, or points so dense in steps that the finest level cannot fill the buckets.
    if stored <= RAW_FACTOR * max_points or (hi >> LEVELS[0]) - (lo >> LEVELS[0]) < max_points:
        return None
    # Rows in range assuming every bucket is used: it also bounds (bucket - first) * max_points
    # in the query far below 2^63.
    level = next(
        (lvl for lvl in LEVELS if (hi >> lvl) - (lo >> lvl) < ROLLUP_FACTOR * max_points),
        LEVELS[-1],
    )
    rows = min(stored, (hi >> level) - (lo >> level) + 1)
    return level if 2 * rows <= stored else None


def rollup_rows(run_id: int, points: list[tuple[str, int, float, float]]) -> list[dict[str, Any]]:
    """The rollup rows of a batch of (key, env_step, wall_time, value) points, for ingest to add
    into ``metric_rollups``; sorted by their primary key (the order row locks are taken in)."""
    if not points:
        return []
    keys = np.array([p[0] for p in points], dtype=object)
    steps = np.array([p[1] for p in points], dtype=np.int64)
    walls = np.array([p[2] for p in points], dtype=np.float64)
    values = np.array([p[3] for p in points], dtype=np.float64)
    names, key_index = np.unique(keys, return_inverse=True)
    rows = []
    for level in LEVELS:
        buckets = steps >> level
        order = np.lexsort((buckets, key_index))
        k, b = key_index[order], buckets[order]
        starts = np.flatnonzero(np.r_[True, (k[1:] != k[:-1]) | (b[1:] != b[:-1])])
        n = np.diff(np.r_[starts, len(order)])
        s, w, v = steps[order], walls[order], values[order]
        columns = zip(
            k[starts].tolist(), b[starts].tolist(), n.tolist(),
            np.minimum.reduceat(s, starts).tolist(), np.maximum.reduceat(s, starts).tolist(),
            np.add.reduceat(s.astype(np.float64), starts).tolist(),
            np.minimum.reduceat(v, starts).tolist(), np.maximum.reduceat(v, starts).tolist(),
            np.add.reduceat(v, starts).tolist(), np.minimum.reduceat(w, starts).tolist(),
            np.add.reduceat(w, starts).tolist(),
            strict=True,
        )  # fmt: skip
        rows += [
            {"run_id": run_id, "key": names[ki], "level": level, "bucket": bi, "n": ni,
             "step_min": s0, "step_max": s1, "step_sum": ss, "value_min": v0, "value_max": v1,
             "value_sum": vs, "wall_min": w0, "wall_sum": ws}
            for ki, bi, ni, s0, s1, ss, v0, v1, vs, w0, ws in columns
        ]  # fmt: skip
    rows.sort(key=lambda r: (r["key"], r["level"], r["bucket"]))
    return rows


def backfill_rollups(connection: Connection) -> None:
    """Rollups of every stored point, into an empty ``metric_rollups`` (the bench fills points in
    bulk; migration 0004 does the same for the runs stored before it): the finest level from the
    points, each coarser one from the level below. Literal widths: PostgreSQL matches a GROUP BY
    expression to the selected one only when they are the same text."""
    columns = ", ".join(c.name for c in MetricRollup.__table__.c)
    first = LEVELS[0]
    connection.execute(text(
        f"INSERT INTO metric_rollups ({columns}) "
        f"SELECT run_id, key, {first}, env_step / {1 << first}, count(*), min(env_step), "
        "max(env_step), sum(CAST(env_step AS FLOAT)), min(value), max(value), sum(value), "
        f"min(wall_time), sum(wall_time) FROM metrics GROUP BY run_id, key, env_step / {1 << first}"
    ))  # fmt: skip
    for finer, level in zip(LEVELS, LEVELS[1:], strict=False):
        ratio = 1 << (level - finer)
        connection.execute(text(
            f"INSERT INTO metric_rollups ({columns}) "
            f"SELECT run_id, key, {level}, bucket / {ratio}, sum(n), min(step_min), "
            "max(step_max), sum(step_sum), min(value_min), max(value_max), sum(value_sum), "
            f"min(wall_min), sum(wall_sum) FROM metric_rollups WHERE level = {finer} "
            f"GROUP BY run_id, key, bucket / {ratio}"
        ))  # fmt: skip


def _from_points(
    session: Session, run_id: int, key: str, max_points: int, with_wall_time: bool
) -> Series:
    in_series = (Metric.run_id == run_id, Metric.key == key)
    # Uncorrelated scalar subqueries: both databases evaluate them once, from the index
    # (run_id, key, env_step), instead of scanning the series for its range.
    lo = select(func.min(Metric.env_step)).where(*in_series).scalar_subquery()
    hi = select(func.max(Metric.env_step)).where(*in_series).scalar_subquery()
    bucket = ((Metric.env_step - lo) * max_points // (hi - lo + 1)).label("bucket")
    columns = [bucket, Metric.env_step, Metric.value]
    if with_wall_time:
        columns.append(Metric.wall_time)
    rows = select(*columns).where(*in_series).subquery()
    aggregates = [
        func.count(),
        # As a float: PostgreSQL's AVG of a bigint is a numeric (a Decimal per bucket in Python).
        func.avg(cast(rows.c.env_step, Float)),
        func.avg(rows.c.value),
        func.min(rows.c.value),
        func.max(rows.c.value),
    ]
    if with_wall_time:
        aggregates += [func.avg(rows.c.wall_time), func.min(rows.c.wall_time)]
    # Grouping on the subquery's column, not on the expression: PostgreSQL would not see two
    # renderings of the expression (with separate bound parameters) as the same group key.
    query = select(*aggregates).group_by(rows.c.bucket).order_by(rows.c.bucket)
    buckets = _rows(session, query)
    stored = sum(row[0] for row in buckets)
    if len(buckets) < stored <= max_points:
        return _raw(session, run_id, key, stored, with_wall_time)
    return _series(key, stored, buckets, len(aggregates), with_wall_time)


def _rows(session: Session, query: Select[Any]) -> Sequence[Row[Any]]:
    """The rows of a Core query, without the ORM's per-row processing (a tenth of a 10-series
    request's time on PostgreSQL, for rows that are plain numbers)."""
    return session.connection().execute(query).all()


def _series(
    key: str, stored: int, buckets: Sequence[Row[Any]], width: int, with_wall_time: bool
) -> Series:
    """A Series from bucket rows (count, mean step, mean, min, max[, mean wall, first wall])."""
    columns_out = list(zip(*buckets, strict=True)) if buckets else [()] * width
    wall = _floats(columns_out[5]) if with_wall_time else None
    return Series(
        key=key,
        stored=stored,
        env_step=np.rint(_floats(columns_out[1])).astype(np.int64),
        value=_floats(columns_out[2]),
        min=_floats(columns_out[3]),
        max=_floats(columns_out[4]),
        wall_time=wall,
        first_wall_time=float(min(columns_out[6])) if with_wall_time and buckets else None,
    )


def _raw(session: Session, run_id: int, key: str, stored: int, with_wall_time: bool) -> Series:
    """A short series whose uneven steps shared buckets: its points, as stored (bounded by
    max_points, so this is cheap)."""
    query = (
        select(Metric.env_step, Metric.value, Metric.wall_time)
        .where(Metric.run_id == run_id, Metric.key == key)
        .order_by(Metric.env_step, Metric.id)
    )
    steps, values, walls = (list(c) for c in zip(*session.execute(query).all(), strict=True))
    value = _floats(values)
    wall = _floats(walls)
    return Series(
        key=key,
        stored=stored,
        env_step=np.asarray(steps, dtype=np.int64),
        value=value,
        min=value,
        max=value,
        wall_time=wall if with_wall_time else None,
        first_wall_time=float(wall.min()) if with_wall_time else None,
    )


def metric_keys(session: Session, run_id: int) -> list[tuple[str, int]]:
    query = (
        select(Metric.key, func.count())
        .where(Metric.run_id == run_id)
        .group_by(Metric.key)
        .order_by(Metric.key)
    )
    return [(key, count) for key, count in session.execute(query)]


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
