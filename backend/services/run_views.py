"""What the API shows of runs: each run with its label counts and group tags, and its events."""

from datetime import datetime

from sqlalchemy import case, func, select
from sqlalchemy.orm import Session

from backend.db.models import Event, Label, PairLabel, Run, RunGroup
from backend.schemas.runs import RunOut


def run_events(session: Session, run_id: int, after: int, limit: int) -> list[Event]:
    """The run's events with an id above ``after``, oldest first."""
    query = (
        select(Event)
        .where(Event.run_id == run_id, Event.id > after)
        .order_by(Event.id)
        .limit(limit)
    )
    return list(session.scalars(query))


def run_outs(session: Session, runs: list[Run]) -> list[RunOut]:
    """The page's label counts and group tags in one query each, not one per run; the rest is on
    the run rows."""
    ids = [run.id for run in runs]
    if not ids:
        return []
    # Per run: answers, those that gave no label, the newest; of captions and of pairs alike.
    counts: dict[int, tuple[int, int, datetime | None]] = {}
    for table in (Label, PairLabel):
        failed = func.sum(case((table.parse_status != "ok", 1), else_=0))
        query = (
            select(table.run_id, func.count(), failed, func.max(table.created_at))
            .where(table.run_id.in_(ids))
            .group_by(table.run_id)
        )
        for run_id, total, failures, newest in session.execute(query):
            known = counts.get(run_id, (0, 0, None))
            latest = max(filter(None, (known[2], newest)), default=None)
            counts[run_id] = (known[0] + total, known[1] + (failures or 0), latest)
    group_ids = {run.group_id for run in runs if run.group_id is not None}
    group_tags: dict[int, list[str]] = (
        dict(
            session.execute(
                select(RunGroup.id, RunGroup.tags).where(RunGroup.id.in_(group_ids))
            ).all()
        )
        if group_ids
        else {}
    )
    outs = []
    for run in runs:
        out = RunOut.model_validate(run)
        fps = run.summary.get("fps")
        total, failures, out.last_label_at = counts.get(run.id, (0, 0, None))
        out.labels, out.label_failures = total - failures, failures
        out.fps = fps["last"] if fps else None
        out.group_tags = group_tags.get(run.group_id, []) if run.group_id is not None else []
        outs.append(out)
    return outs
