"""Seed groups: the runs launched together from one config."""

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status
from sqlalchemy import select

from backend.api.deps import SessionDep
from backend.db.models import RunGroup
from backend.schemas.common import Id, Offset
from backend.schemas.runs import RunGroupOut
from backend.services.groups import group_out, groups_out

router = APIRouter(prefix="/groups", tags=["runs"])


@router.get("", response_model=list[RunGroupOut])
def list_groups(
    session: SessionDep,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[Offset, Query()] = 0,
) -> list[RunGroupOut]:
    query = select(RunGroup).order_by(RunGroup.id.desc()).limit(limit).offset(offset)
    return groups_out(session, list(session.scalars(query)))


@router.get("/{group_id}", response_model=RunGroupOut)
def get_group(group_id: Id, session: SessionDep) -> RunGroupOut:
    group = session.get(RunGroup, group_id)
    if group is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"group {group_id} not found")
    return group_out(session, group)
