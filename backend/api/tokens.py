from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status

from backend.api.deps import AdminToken, SessionDep
from backend.db.models import Token
from backend.schemas.common import Id
from backend.schemas.tokens import TokenCreate, TokenCreated, TokenOut
from backend.services.tokens import create_token, list_tokens, revoke_token

router = APIRouter(prefix="/tokens", tags=["tokens"])


@router.post("", response_model=TokenCreated, status_code=status.HTTP_201_CREATED)
def create(body: TokenCreate, session: SessionDep, _token: AdminToken) -> TokenCreated:
    token, secret = create_token(session, body.name, body.role)
    session.commit()
    return TokenCreated(id=token.id, name=token.name, role=body.role, token=secret)


@router.get("", response_model=list[TokenOut])
def list_all(
    session: SessionDep,
    _token: AdminToken,
    runs: Annotated[bool, Query(description="Include the runs' own tokens.")] = False,
) -> list[TokenOut]:
    return [TokenOut.model_validate(t) for t in list_tokens(session, include_run_tokens=runs)]


@router.delete("/{token_id}", response_model=TokenOut)
def revoke(token_id: Id, session: SessionDep, _token: AdminToken) -> TokenOut:
    """Revoke a token: refused from the next request on (the caller's own too)."""
    token = session.get(Token, token_id)
    if token is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"token {token_id} does not exist")
    revoke_token(session, token)
    session.commit()
    session.refresh(token)  # the time as stored (and listed), not the one set in memory
    return TokenOut.model_validate(token)
