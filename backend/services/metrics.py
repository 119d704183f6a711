"""Reading a run's metric series: min/max-preserving downsampling in SQL, and the keys it has.

Downsampling is one SQL query per series: the env-step range of the series is cut into at most
``max_points`` equal buckets, ``bucket = (env_step - lo) * n / (hi - lo + 1)`` in integer
arithmetic (the same in SQLite and PostgreSQL), and each bucket returns its min, max and mean value
and its mean env step. Keeping min and max means a one-step spike survives any zoom level; the
mean at the mean step is exact for a curve that is linear within the bucket. Long series read
their rollups (``backend/services/rollups.py``) instead of their points, by the same formula.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import BigInteger, ColumnElement, Float, cast, func, select
from sqlalchemy.orm import Session

from backend.db import dialect
from backend.db.models import Metric, MetricRollup
from backend.services.rollups import LEVELS, rollup_level

DEFAULT_MAX_POINTS = 2000
MAX_MAX_POINTS = 10_000
MAX_KEYS = 20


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
    return _series(
        key, int(stored), dialect.number_rows(session, query), len(aggregates), with_wall_time
    )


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
    buckets = dialect.number_rows(session, query)
    stored = sum(row[0] for row in buckets)
    if len(buckets) < stored <= max_points:
        return _raw(session, run_id, key, stored, with_wall_time)
    return _series(key, stored, buckets, len(aggregates), with_wall_time)


def _series(
    key: str, stored: int, buckets: Sequence[Sequence[Any]], width: int, with_wall_time: bool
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
