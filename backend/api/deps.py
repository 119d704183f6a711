"""Request dependencies: a database session per request, and token auth by role."""

from collections.abc import Callable, Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from backend.db.models import Token
from backend.db.session import session_scope
from backend.services.tokens import find_token


def get_session(request: Request) -> Iterator[Session]:
    yield from session_scope(request.app.state.session_factory)


SessionDep = Annotated[Session, Depends(get_session)]
_bearer = HTTPBearer(auto_error=False)

# Which roles may call an endpoint that requires a given role.
ALLOWED_ROLES = {"admin": {"admin"}, "automation": {"admin", "automation"}}


def require_role(role: str) -> Callable[..., Token]:
    allowed = ALLOWED_ROLES[role]

    def check(
        session: SessionDep,
        credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
    ) -> Token:
        token = find_token(session, credentials.credentials) if credentials else None
        if token is None:
            raise HTTPException(
                status.HTTP_401_UNAUTHORIZED,
                "a valid API token is required (Authorization: Bearer <token>)",
                headers={"WWW-Authenticate": "Bearer"},
            )
        if token.role not in allowed:
            raise HTTPException(
                status.HTTP_403_FORBIDDEN, f"this action needs the {role} role, not {token.role}"
            )
        return token

    return check


AdminToken = Annotated[Token, Depends(require_role("admin"))]
