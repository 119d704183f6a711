"""Human label overrides: admins correct a label; everyone may read them."""

from collections.abc import Sequence
from typing import Annotated

from fastapi import APIRouter, Query, status

from backend.api.deps import AdminToken, SessionDep
from backend.db.models import LabelOverride
from backend.schemas.captions import OverrideIn, OverrideOut, OverrideQuery
from backend.services.overrides import create_override, list_overrides

router = APIRouter(prefix="/overrides", tags=["overrides"])


@router.post("", response_model=OverrideOut, status_code=status.HTTP_201_CREATED)
def create(body: OverrideIn, session: SessionDep, token: AdminToken) -> LabelOverride:
    override = create_override(session, body, author=token.name)
    session.commit()
    return override


@router.get("", response_model=list[OverrideOut])
def list_(query: Annotated[OverrideQuery, Query()], session: SessionDep) -> Sequence[LabelOverride]:
    return list_overrides(session, query)
