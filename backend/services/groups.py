"""Seed groups as the API shows them, and their pages (newest first)."""

from collections import Counter

from sqlalchemy import or_, select
from sqlalchemy.orm import Session

from backend.db.models import Run, RunGroup
from backend.schemas.runs import GroupListQuery, RunGroupOut, decode_cursor, encode_cursor
from backend.services.run_search import has_tag, like_pattern


def list_groups(session: Session, query: GroupListQuery) -> tuple[list[RunGroup], str | None]:
    stmt = select(RunGroup)
    if query.q:
        dialect = session.get_bind().dialect.name
        stmt = stmt.where(
            or_(
                RunGroup.name.ilike(like_pattern(query.q), escape="\\"),
                has_tag(dialect, RunGroup.tags, query.q),
            )
        )
    if query.cursor is not None:
        stmt = stmt.where(RunGroup.id < decode_cursor(query.cursor, "created", "desc")[1])
    rows = list(session.scalars(stmt.order_by(RunGroup.id.desc()).limit(query.limit + 1)))
    if len(rows) <= query.limit:
        return rows, None
    last = rows[query.limit - 1]
    return rows[: query.limit], encode_cursor("created", "desc", last.id, last.id)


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
        assert group_id is not None  # selected by group_id IN ids
        run_ids[group_id].append(run_id)
        statuses[group_id][status] += 1
    return [
        RunGroupOut(
            id=g.id,
            name=g.name,
            config=g.config,
            created_at=g.created_at,
            tags=g.tags,
            note=g.note,
            run_ids=run_ids[g.id],
            statuses=dict(statuses[g.id]),
        )
        for g in groups
    ]
