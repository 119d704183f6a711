"""The reads behind the live streams (backend/api/stream.py): where a run stream starts, the
rows it has not sent yet, and the run list's state. The router frames them as Server-Sent
Events; the SQL is here."""

from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import Row, func, select, true
from sqlalchemy.orm import Session

from backend.db.models import Event, Label, Metric, MetricRollup, Run, RunGroup
from backend.services.rollups import LEVELS


@dataclass
class RunRows:
    """A run's rows past a stream's position, oldest first, at most ``limit`` of each kind."""

    points: list[Row[int, str, int, float, float]]  # id, key, env_step, wall_time, value
    labels: list[Row[int, int, float | None, str]]  # id, caption_id, value, parse_status
    events: list[Event]


def stream_start(session: Session, run_id: int) -> tuple[tuple[int, int, int], dict[str, int]]:
    """The newest metric point, label and event of the run (where a fresh stream starts), and
    how many points of each key are stored up to there.

    The newest point and the counts come from one statement, so from one snapshot on either
    database (each statement of a PostgreSQL read-committed transaction sees its own); the counts
    are the rollups' (ingest writes them with the points), a few rows per key."""
    top = LEVELS[-1]
    newest = select(func.max(Metric.id).label("id")).where(Metric.run_id == run_id).subquery()
    counts = (
        select(MetricRollup.key, func.sum(MetricRollup.n).label("n"))
        .where(MetricRollup.run_id == run_id, MetricRollup.level == top)
        .group_by(MetricRollup.key)
        .subquery()
    )
    rows = session.execute(
        select(newest.c.id, counts.c.key, counts.c.n).select_from(newest.outerjoin(counts, true()))
    ).all()

    def newest_of(column: Any, where: Any) -> int:
        return session.scalar(select(func.max(column)).where(where)) or 0

    position = (
        rows[0].id or 0,
        newest_of(Label.id, Label.run_id == run_id),
        newest_of(Event.id, Event.run_id == run_id),
    )
    return position, {r.key: int(r.n) for r in rows if r.key is not None}


def rows_after(
    session: Session, run_id: int, metric: int, label: int, event: int, limit: int
) -> RunRows:
    points = session.execute(
        select(Metric.id, Metric.key, Metric.env_step, Metric.wall_time, Metric.value)
        .where(Metric.run_id == run_id, Metric.id > metric)
        .order_by(Metric.id)
        .limit(limit)
    ).all()
    labels = session.execute(
        select(Label.id, Label.caption_id, Label.value, Label.parse_status)
        .where(Label.run_id == run_id, Label.id > label)
        .order_by(Label.id)
        .limit(limit)
    ).all()
    events = session.scalars(
        select(Event)
        .where(Event.run_id == run_id, Event.id > event)
        .order_by(Event.id)
        .limit(limit)
    ).all()
    return RunRows(list(points), list(labels), list(events))


def utc(moment: datetime) -> datetime:
    """Comparable across dialects: SQLite gives naive UTC datetimes, PostgreSQL aware ones."""
    return moment.replace(tzinfo=UTC) if moment.tzinfo is None else moment.astimezone(UTC)


def run_list_state(session: Session) -> dict[int, tuple[str, int, datetime]]:
    """Every run's (status, env steps, updated at): what the run list stream compares. A run
    shows its seed group's tags, so its stamp is the later of its own and its group's."""
    rows = session.execute(
        select(Run.id, Run.status, Run.env_steps, Run.updated_at, RunGroup.updated_at)
        .outerjoin(RunGroup, Run.group_id == RunGroup.id)
    ).all()  # fmt: skip
    state: dict[int, tuple[str, int, datetime]] = {}
    for run_id, status, env_steps, run_stamp, group_stamp in rows:
        stamp = utc(run_stamp) if group_stamp is None else max(utc(run_stamp), utc(group_stamp))
        state[run_id] = (status, env_steps, stamp)
    return state


def runs_by_id(session: Session, ids: list[int]) -> list[Run]:
    return list(session.scalars(select(Run).where(Run.id.in_(ids)).order_by(Run.id)))
