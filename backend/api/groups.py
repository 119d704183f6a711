"""Seed groups: the runs launched together from one config; their name, tags and note."""

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status
from sqlalchemy.orm import Session

from backend.api.deps import AutomationToken, SessionDep
from backend.db.models import RunGroup
from backend.schemas.common import Id
from backend.schemas.runs import GroupListQuery, GroupPatch, RunGroupOut, RunGroupPage
from backend.services.groups import group_out, groups_out
from backend.services.groups import list_groups as search_groups
from backend.services.runs import edit

router = APIRouter(prefix="/groups", tags=["runs"])


@router.get("", response_model=RunGroupPage)
def list_groups(query: Annotated[GroupListQuery, Query()], session: SessionDep) -> RunGroupPage:
    groups, next_cursor = search_groups(session, query)
    return RunGroupPage(items=groups_out(session, groups), next_cursor=next_cursor)


def _group_or_404(session: Session, group_id: int) -> RunGroup:
    group = session.get(RunGroup, group_id)
    if group is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"group {group_id} not found")
    return group


@router.get("/{group_id}", response_model=RunGroupOut)
def get_group(group_id: Id, session: SessionDep) -> RunGroupOut:
    return group_out(session, _group_or_404(session, group_id))


@router.patch("/{group_id}", response_model=RunGroupOut)
def patch_group(
    group_id: Id, body: GroupPatch, session: SessionDep, _token: AutomationToken
) -> RunGroupOut:
    """Rename, tag or annotate the seed group; the fields left out keep their value."""
    group = _group_or_404(session, group_id)
    edit(group, body)
    session.commit()
    return group_out(session, group)
