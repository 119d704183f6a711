"""The caption browser: captions with their LLM labels and the human override in force."""

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status

from backend.api.deps import SessionDep
from backend.schemas.captions import CaptionOut, CaptionPage, CaptionQuery
from backend.schemas.common import Id
from backend.services.captions import get_caption, search_captions

router = APIRouter(prefix="/captions", tags=["captions"])


@router.get("", response_model=CaptionPage)
def search(query: Annotated[CaptionQuery, Query()], session: SessionDep) -> CaptionPage:
    return search_captions(session, query)


@router.get("/{caption_id}", response_model=CaptionOut)
def get(
    caption_id: Id,
    session: SessionDep,
    prompt_version_id: Annotated[Id | None, Query()] = None,
) -> CaptionOut:
    caption = get_caption(session, caption_id, prompt_version_id)
    if caption is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"caption {caption_id} not found")
    return caption
