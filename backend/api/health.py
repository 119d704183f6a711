from dataclasses import asdict

from fastapi import APIRouter, Request
from sqlalchemy import text

from backend import __version__
from backend.api.deps import SessionDep
from backend.schemas.health import Health, LLMHealth
from backend.services.llm_check import QUICK_PROBE_S, probe
from backend.settings import llm_key

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health)
def health(request: Request, session: SessionDep) -> Health:
    session.execute(text("SELECT 1"))
    settings = request.app.state.settings
    llm = None
    if settings.llm_url:
        timeout = min(settings.llm_probe_timeout_s, QUICK_PROBE_S)
        llm = LLMHealth(**asdict(probe(settings.llm_url, timeout, llm_key(settings))))
    return Health(
        status="ok",
        version=__version__,
        database=request.app.state.engine.dialect.name,
        llm_url=settings.llm_url,
        llm=llm,
    )
