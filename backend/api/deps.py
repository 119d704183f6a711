"""Request dependencies: what the app holds (settings, schedulers, the database), a session per
request, and token auth by role. Routes take these as parameters, never from ``request.app``.

Roles: ``admin`` may do everything; ``automation`` launches, cancels and reads (scripts, CI);
``run`` is the token a trainer gets for its own run and may only report into that run.
"""

from collections.abc import Callable, Iterator, Mapping
from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from backend.db.models import Run, Token
from backend.db.session import session_scope
from backend.scheduler.base import Scheduler
from backend.schemas.common import Id
from backend.services.tokens import find_token
from backend.settings import Settings


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_schedulers(request: Request) -> Mapping[str, Scheduler]:
    return request.app.state.schedulers


def get_engine(request: Request) -> Engine:
    return request.app.state.engine


def get_session_factory(request: Request) -> sessionmaker[Session]:
    """For the routes that stream: their response outlives the request's own session."""
    return request.app.state.session_factory


SettingsDep = Annotated[Settings, Depends(get_settings)]
SchedulersDep = Annotated[Mapping[str, Scheduler], Depends(get_schedulers)]
EngineDep = Annotated[Engine, Depends(get_engine)]
SessionFactoryDep = Annotated[sessionmaker[Session], Depends(get_session_factory)]


def get_session(factory: SessionFactoryDep) -> Iterator[Session]:
    yield from session_scope(factory)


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
