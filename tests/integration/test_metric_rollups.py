"""Metric rollups on SQLite and PostgreSQL: written by ingest (and by migration 0004's backfill),
read by long curves, and equal to what the raw points give."""

from datetime import UTC, datetime

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import MetaData, Table, func, insert, select

from backend.db import dialect, migrate
from backend.db.models import Metric, MetricRollup
from backend.db.session import make_engine, make_session_factory
from backend.services.rollups import LEVELS, rollup_level, rollup_rows
from tests.support.api import create_run_row

ROLLUP_COLUMNS = ("n", "step_min", "step_max", "step_sum", "value_min", "value_max",
                  "value_sum", "wall_min", "wall_sum")  # fmt: skip


def _points(key: str, steps, values) -> list[dict]:
    return [{"key": key, "env_step": int(s), "wall_time": float(s) / 100, "value": float(v)}
            for s, v in zip(steps, values, strict=True)]  # fmt: skip


def _ingest(client: TestClient, run_id: int, headers: dict, batch_id: str, points) -> dict:
    response = client.post(
        f"/api/runs/{run_id}/ingest", json={"batch_id": batch_id, "metrics": points},
        headers=headers,
    )  # fmt: skip
    assert response.status_code == 200, response.text
    return response.json()


def _curve(client: TestClient, run_id: int, key: str, max_points: int) -> dict:
    response = client.get(
        f"/api/runs/{run_id}/metrics", params={"key": key, "max_points": max_points}
    )
    assert response.status_code == 200, response.text
    return response.json()["series"][0]


def _rollups(client: TestClient, run_id: int) -> dict[tuple, tuple]:
    with make_session_factory(client.app.state.engine)() as session:
        rows = session.execute(
            select(MetricRollup.key, MetricRollup.level, MetricRollup.bucket,
                   *(MetricRollup.__table__.c[c] for c in ROLLUP_COLUMNS))
            .where(MetricRollup.run_id == run_id)
        )  # fmt: skip
        return {tuple(r[:3]): tuple(r[3:]) for r in rows}


def _expected_rollups(points: list[dict]) -> dict[tuple, tuple]:
    """The rollups of ``points`` computed here from first principles, one point at a time."""
    out: dict[tuple, list] = {}
    for p in points:
        for level in LEVELS:
            step, value, wall = p["env_step"], p["value"], p["wall_time"]
            row = out.setdefault((p["key"], level, step >> level),
                                 [0, step, step, 0.0, value, value, 0.0, wall, 0.0])  # fmt: skip
            row[0] += 1
            row[1], row[2] = min(row[1], step), max(row[2], step)
            row[3] += step
            row[4], row[5] = min(row[4], value), max(row[5], value)
            row[6] += value
            row[7] = min(row[7], wall)
            row[8] += wall
    return {k: tuple(v) for k, v in out.items()}


def _assert_same(got: dict[tuple, tuple], expected: dict[tuple, tuple]) -> None:
    assert got.keys() == expected.keys()
    for key, row in expected.items():
        assert got[key] == pytest.approx(row, rel=1e-12, abs=1e-9), key


def test_aligned_rollup_curve_equals_point_downsampling_with_its_spike(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    rng = np.random.default_rng(1)
    steps = np.arange(32_768)
    values = rng.normal(0, 1, len(steps))
    values[12_345] = 1e6  # one point: only the max of its bucket keeps it
    points = _points("reward", steps, values)
    for i, start in enumerate(range(0, len(points), 10_000)):  # batches cut inside rollup blocks
        _ingest(client, run_id, headers, f"b{i}", points[start : start + 10_000])
    max_points = 8
    # Level 10 has 32 rows here, 4 per output bucket: its boundaries are the points' boundaries.
    assert rollup_level(len(steps), 0, int(steps[-1]), max_points) == 10

    curve = _curve(client, run_id, "reward", max_points)
    bucket = steps * max_points // len(steps)
    assert curve["stored"] == len(steps) and curve["shown"] == max_points
    assert curve["min"] == [values[bucket == b].min() for b in range(max_points)]
    assert curve["max"] == [values[bucket == b].max() for b in range(max_points)]
    assert curve["value"] == pytest.approx(
        [values[bucket == b].mean() for b in range(max_points)], abs=1e-9
    )
    assert curve["env_step"] == [round(steps[bucket == b].mean()) for b in range(max_points)]
    assert max(curve["max"]) == 1e6 and sorted(curve["max"])[-2] < 10


def test_unaligned_rollup_curve_keeps_shape_and_extremes(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    steps = np.arange(40_000) * 200
    values = steps * 1e-6  # linear: each bucket's mean sits on the line at its mean step
    values[31_337], values[7] = 50.0, -50.0
    points = _points("len", steps, values)
    _ingest(client, run_id, headers, "a", points[:25_000])
    _ingest(client, run_id, headers, "b", points[25_000:])
    assert rollup_level(len(steps), 0, int(steps[-1]), 500) == 12

    curve = _curve(client, run_id, "len", 500)
    assert curve["stored"] == 40_000 and 450 <= curve["shown"] <= 500
    shown = np.array(curve["env_step"])
    assert np.all(np.diff(shown) > 0) and shown[0] >= 0 and shown[-1] <= steps[-1]
    assert max(curve["max"]) == 50.0 and min(curve["min"]) == -50.0
    lo, mid, hi = (np.array(curve[k]) for k in ("min", "value", "max"))
    assert np.all(lo <= mid) and np.all(mid <= hi)
    plain = (lo > -1) & (hi < 10)  # buckets without the spike or the dip
    assert plain.sum() >= len(shown) - 2
    assert mid[plain] == pytest.approx(shown[plain] * 1e-6, abs=2e-6)


def test_overlapping_batches_add_up_and_a_replay_adds_nothing(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    rng = np.random.default_rng(2)
    first = _points("reward", np.arange(0, 300_000, 97), rng.normal(size=3093))
    first += _points("fps", np.arange(0, 200_000, 1000), rng.normal(size=200))
    # Same key, overlapping steps (a trainer restarted from an older checkpoint logs them again).
    second = _points("reward", np.arange(150_000, 500_000, 89), rng.normal(size=3933))
    assert _ingest(client, run_id, headers, "first", first)["applied"]
    assert _ingest(client, run_id, headers, "second", second)["applied"]
    assert not _ingest(client, run_id, headers, "first", first)["applied"]
    _assert_same(_rollups(client, run_id), _expected_rollups(first + second))

    with make_session_factory(client.app.state.engine)() as session:
        for level in LEVELS:
            n = session.scalar(
                select(func.sum(MetricRollup.n)).where(
                    MetricRollup.run_id == run_id, MetricRollup.level == level
                )
            )
            assert n == session.scalar(select(func.count()).where(Metric.run_id == run_id))


def test_number_rows_are_the_rows_sqlalchemy_returns(client: TestClient) -> None:
    """The curves' rows, read past SQLAlchemy's Result (in binary format on PostgreSQL): the same
    values and Python types as through it, for bigint, float and aggregate columns."""
    run_id, headers = create_run_row(client)
    steps = np.arange(0, 5000, 7)
    _ingest(client, run_id, headers, "b0", _points("reward", steps, np.sin(steps) * 1e3 / 7))
    level = LEVELS[0]
    rollup = MetricRollup
    query = (
        select(rollup.bucket, func.sum(rollup.n), func.min(rollup.value_min),
               func.sum(rollup.value_sum) / 3.0, rollup.key)
        .where(rollup.run_id == run_id, rollup.level == level, rollup.bucket.in_([0, 2, 4]))
        .group_by(rollup.bucket, rollup.key)
        .order_by(rollup.bucket)
    )  # fmt: skip
    with make_session_factory(client.app.state.engine)() as session:
        through_result = [tuple(row) for row in session.execute(query)]
        fast = [tuple(row) for row in dialect.number_rows(session, query)]
    assert len(through_result) == 3 and fast == through_result
    assert [type(v) for v in fast[0]] == [type(v) for v in through_result[0]]


def test_rollup_rows_of_a_batch_are_the_sums_of_its_points() -> None:
    points = _points("a", [5, 1030, 1025, 7, 1 << 40], [1.0, -2.0, 3.0, 4.0, 5.0])
    points += _points("b", [5], [9.0])
    rows = rollup_rows(3, [(p["key"], p["env_step"], p["wall_time"], p["value"]) for p in points])
    got = {(r["key"], r["level"], r["bucket"]): tuple(r[c] for c in ROLLUP_COLUMNS) for r in rows}
    _assert_same(got, _expected_rollups(points))
    assert [(r["key"], r["level"], r["bucket"]) for r in rows] == sorted(got)
    assert all(r["run_id"] == 3 for r in rows)


def test_migration_backfills_rollups_of_runs_stored_before_it(database_url: str) -> None:
    migrate.upgrade(database_url, "0003")
    engine = make_engine(database_url)
    rng = np.random.default_rng(3)
    points = _points("reward", np.arange(0, 5_000_000, 1234), rng.normal(size=4052))
    points += _points("len", [0, 1, 1 << 30], [1.0, 2.0, 3.0])
    try:
        # The runs table as 0003 left it: today's model has columns later revisions add.
        runs_0003 = Table("runs", MetaData(), autoload_with=engine)
        with make_session_factory(engine)() as session:
            run_id = session.execute(
                insert(runs_0003).returning(runs_0003.c.id),
                {"name": "old", "task": "score", "method": "none", "seed": 0, "config": {},
                 "status": "succeeded", "scheduler": "local", "created_at": datetime.now(UTC)},
            ).scalar_one()  # fmt: skip
            session.execute(insert(Metric), [{"run_id": run_id, **p} for p in points])
            session.commit()
        migrate.upgrade(database_url)
        with make_session_factory(engine)() as session:
            rows = session.execute(
                select(MetricRollup.key, MetricRollup.level, MetricRollup.bucket,
                       *(MetricRollup.__table__.c[c] for c in ROLLUP_COLUMNS))
                .where(MetricRollup.run_id == run_id)
            )  # fmt: skip
            got = {tuple(r[:3]): tuple(r[3:]) for r in rows}
    finally:
        engine.dispose()
    _assert_same(got, _expected_rollups(points))
