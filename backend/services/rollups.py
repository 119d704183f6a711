"""Metric rollups: per-series sums over fixed env-step blocks, added by ingest with every batch and
read by the curves of long series; apart so that writers, readers and the backfill share one LEVELS.

``metric_rollups`` holds, for each level of ``LEVELS``, the count, min, max and sums of the points
with ``env_step >> level == bucket``. A series with more than ``RAW_FACTOR x max_points`` points is
downsampled (``backend/services/metrics.py``) over the rows of one level, the finest that has at
most ``ROLLUP_FACTOR x max_points`` rows in the series' range: a few thousand rows, whatever the
number of points (min of mins, max of maxes, means weighted by the counts). Output buckets are
then unions of whole rollup rows: the same as over the points when the boundaries align, off by
less than one rollup row (a 1/``ROLLUP_FACTOR``-th of the series or less) otherwise. A series
without rollups (written outside ingest) is read from its points.
"""

from typing import Any

import numpy as np
from sqlalchemy import Connection, text

from backend.db.models import MetricRollup

# Rollup levels: bucket widths of 2^10 .. 2^24 env steps, 4x apart, so that some level has between
# 2 and 8 rows per output bucket for any series range up to ~2^35 steps at 2,000 points.
LEVELS = (10, 12, 14, 16, 18, 20, 22, 24)
RAW_FACTOR = 4  # a series of at most this x max_points points is read from its points (exact)
ROLLUP_FACTOR = 8  # rows of the chosen level in the range: at most this x max_points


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
