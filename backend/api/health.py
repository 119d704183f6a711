from dataclasses import asdict

from fastapi import APIRouter

from backend import __version__
from backend.api.deps import EngineDep, SessionDep, SettingsDep
from backend.schemas.health import Health, LLMHealth
from backend.services.health import check_database
from backend.services.llm_check import probe_own_server

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health)
def health(session: SessionDep, settings: SettingsDep, engine: EngineDep) -> Health:
    check_database(session)
    server = probe_own_server(settings)
    llm = LLMHealth(**asdict(server)) if server is not None else None
    return Health(
        status="ok",
        version=__version__,
        database=engine.dialect.name,
        llm_url=settings.llm_url,
        llm=llm,
    )
