"""Request dependencies: a database session per request, and token auth by role.

Roles: ``admin`` may do everything; ``automation`` launches, cancels and reads (scripts, CI);
``run`` is the token a trainer gets for its own run and may only report into that run.
"""

from collections.abc import Callable, Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from backend.db.models import Run, Token
from backend.db.session import session_scope
from backend.schemas.common import Id
from backend.services.tokens import find_token


def get_session(request: Request) -> Iterator[Session]:
    yield from session_scope(request.app.state.session_factory)


SessionDep = Annotated[Session, Depends(get_session)]
_bearer = HTTPBearer(auto_error=False)

# Which roles may call an endpoint that requires a given role.
ALLOWED_ROLES = {"admin": {"admin"}, "automation": {"admin", "automation"}}


def _token(session: Session, credentials: HTTPAuthorizationCredentials | None) -> Token:
    token = find_token(session, credentials.credentials) if credentials else None
    if token is None:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            "a valid API token is required (Authorization: Bearer <token>)",
            headers={"WWW-Authenticate": "Bearer"},
        )
    return token


Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]


def require_role(role: str) -> Callable[..., Token]:
    allowed = ALLOWED_ROLES[role]

    def check(session: SessionDep, credentials: Credentials) -> Token:
        token = _token(session, credentials)
        if token.role not in allowed:
            raise HTTPException(
                status.HTTP_403_FORBIDDEN, f"this action needs the {role} role, not {token.role}"
            )
        return token

    return check


def require_run_reporter(
    session: SessionDep, credentials: Credentials, run_id: Annotated[Id, Path()]
) -> Token:
    """The run's own token (or an admin's) for the trainer endpoints under /runs/{run_id}."""
    token = _token(session, credentials)
    if token.role == "admin" or (token.role == "run" and token.run_id == run_id):
        return token
    raise HTTPException(
        status.HTTP_403_FORBIDDEN,
        f"this token may not report into run {run_id}"
        if token.role == "run"
        else f"reporting needs run {run_id}'s own token, not the {token.role} role",
    )


def get_run_or_404(session: Session, run_id: int) -> Run:
    run = session.get(Run, run_id)
    if run is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"run {run_id} not found")
    return run


AdminToken = Annotated[Token, Depends(require_role("admin"))]
AutomationToken = Annotated[Token, Depends(require_role("automation"))]
RunReporterToken = Annotated[Token, Depends(require_run_reporter)]
