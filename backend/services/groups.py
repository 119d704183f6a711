"""Seed groups as the API shows them."""

from collections import Counter

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Run, RunGroup
from backend.schemas.runs import RunGroupOut


def group_out(session: Session, group: RunGroup) -> RunGroupOut:
    return groups_out(session, [group])[0]


def groups_out(session: Session, groups: list[RunGroup]) -> list[RunGroupOut]:
    ids = [g.id for g in groups]
    rows = session.execute(
        select(Run.group_id, Run.id, Run.status).where(Run.group_id.in_(ids)).order_by(Run.id)
    ).all()
    run_ids: dict[int, list[int]] = {g: [] for g in ids}
    statuses: dict[int, Counter[str]] = {g: Counter() for g in ids}
    for group_id, run_id, status in rows:
        run_ids[group_id].append(run_id)
        statuses[group_id][status] += 1
    return [
        RunGroupOut(
            id=g.id,
            name=g.name,
            config=g.config,
            created_at=g.created_at,
            run_ids=run_ids[g.id],
            statuses=dict(statuses[g.id]),
        )
        for g in groups
    ]
