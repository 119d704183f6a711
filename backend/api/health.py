from dataclasses import asdict

from fastapi import APIRouter, Request
from sqlalchemy import text

from backend import __version__
from backend.api.deps import SessionDep
from backend.schemas.health import Health, LLMHealth
from backend.services.llm_check import probe_own_server

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health)
def health(request: Request, session: SessionDep) -> Health:
    session.execute(text("SELECT 1"))
    settings = request.app.state.settings
    server = probe_own_server(settings)
    llm = LLMHealth(**asdict(server)) if server is not None else None
    return Health(
        status="ok",
        version=__version__,
        database=request.app.state.engine.dialect.name,
        llm_url=settings.llm_url,
        llm=llm,
    )
