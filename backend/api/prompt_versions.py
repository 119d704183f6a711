"""Prompt versions: listed, read and created; never updated or deleted (runs pin them)."""

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status
from sqlalchemy import select

from backend.api.deps import AdminToken, SessionDep
from backend.db.models import Goal, PromptVersion
from backend.schemas.common import PromptKind
from backend.schemas.prompts import PromptVersionCreate, PromptVersionOut
from backend.services.prompts import create_version

router = APIRouter(prefix="/prompt-versions", tags=["prompts"])


@router.get("", response_model=list[PromptVersionOut])
def list_versions(
    session: SessionDep,
    goal: Annotated[str | None, Query(max_length=64)] = None,
    kind: PromptKind | None = None,
) -> list[PromptVersion]:
    query = select(PromptVersion).join(Goal)
    if goal is not None:
        query = query.where(Goal.name == goal)
    if kind is not None:
        query = query.where(PromptVersion.kind == kind)
    query = query.order_by(Goal.id, PromptVersion.kind, PromptVersion.version.desc())
    return list(session.scalars(query))


@router.get("/{version_id}", response_model=PromptVersionOut)
def get_version(version_id: int, session: SessionDep) -> PromptVersion:
    version = session.get(PromptVersion, version_id)
    if version is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"prompt version {version_id} not found")
    return version


@router.post("", response_model=PromptVersionOut, status_code=status.HTTP_201_CREATED)
def create(body: PromptVersionCreate, session: SessionDep, token: AdminToken) -> PromptVersion:
    version = create_version(session, body, author=token.name)
    session.commit()
    return version
