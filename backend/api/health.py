from fastapi import APIRouter, Request
from sqlalchemy import text

from backend import __version__
from backend.api.deps import SessionDep
from backend.schemas.health import Health

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health)
def health(request: Request, session: SessionDep) -> Health:
    session.execute(text("SELECT 1"))
    return Health(
        status="ok",
        version=__version__,
        database=request.app.state.engine.dialect.name,
        llm_url=request.app.state.settings.llm_url,
    )
