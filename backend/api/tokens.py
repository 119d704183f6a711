from fastapi import APIRouter, status

from backend.api.deps import AdminToken, SessionDep
from backend.schemas.tokens import TokenCreate, TokenCreated
from backend.services.tokens import create_token

router = APIRouter(prefix="/tokens", tags=["tokens"])


@router.post("", response_model=TokenCreated, status_code=status.HTTP_201_CREATED)
def create(body: TokenCreate, session: SessionDep, _token: AdminToken) -> TokenCreated:
    token, secret = create_token(session, body.name, body.role)
    session.commit()
    return TokenCreated(id=token.id, name=token.name, role=body.role, token=secret)
