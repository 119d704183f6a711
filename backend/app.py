"""The FastAPI application factory."""

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy.exc import OperationalError

from backend import __version__
from backend.api import (
    captions,
    defaults,
    docs,
    episodes,
    exports,
    goals,
    groups,
    health,
    imports,
    ingest,
    metrics,
    overrides,
    prompt_versions,
    run_files,
    run_labels,
    runs,
    stream,
    tokens,
)
from backend.api.text_guard import RejectNul
from backend.db import migrate
from backend.db.session import make_engine, make_session_factory, session_scope
from backend.scheduler import make_schedulers
from backend.services.errors import FieldError
from backend.services.prompts import seed_defaults
from backend.services.runs import queue_demo_run
from backend.services.supervisor import RunSupervisor
from backend.settings import Settings, get_settings

log = logging.getLogger("oni.backend")

FRONTEND_MISSING = """<!doctype html><title>ONI Lab</title>
<p>The dashboard is not built. Run <code>make run</code> (it builds <code>frontend/</code>).
The REST API is at <a href="/docs">/docs</a>.</p>"""


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()
    url = settings.resolved_database_url

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        migrate.upgrade(url)
        app.state.engine = make_engine(url)
        app.state.session_factory = make_session_factory(app.state.engine)
        for session in session_scope(app.state.session_factory):
            seed_defaults(session)
            if settings.demo_run:
                queue_demo_run(session, settings)
        log.info("database ready: %s", app.state.engine.url.render_as_string(hide_password=True))
        app.state.schedulers = make_schedulers(settings)
        supervisor = RunSupervisor(app.state.session_factory, app.state.schedulers, settings)
        app.state.supervisor = supervisor
        if settings.supervise:
            supervisor.start()
        yield
        if settings.supervise:
            supervisor.stop()  # runs keep going: a restarted backend adopts them
        app.state.engine.dispose()

    app = FastAPI(
        title="ONI Lab",
        version=__version__,
        lifespan=lifespan,
        docs_url=None,  # api/docs.py serves both pages with local assets
        redoc_url=None,
        openapi_url="/api/openapi.json",
    )
    app.state.settings = settings
    app.add_middleware(RejectNul)

    @app.exception_handler(RequestValidationError)
    async def _invalid(_request: Request, err: RequestValidationError) -> JSONResponse:
        # Without the inputs: echoing a 50,000-row batch back helps no one, and a NaN input
        # would make the answer itself unserialisable (a 500).
        errors = [{k: v for k, v in e.items() if k != "input"} for e in err.errors()]
        return JSONResponse(status_code=422, content={"detail": jsonable_encoder(errors)})

    @app.exception_handler(OperationalError)
    async def _database_down(_request: Request, err: OperationalError) -> JSONResponse:
        # A restarting or unreachable database is the server's state, not the request's fault:
        # 503 tells clients (the trainer's reporter) to retry; nothing was written.
        log.warning("database unavailable: %s", err.orig)
        return JSONResponse(
            status_code=503,
            content={"detail": "the database is unavailable; retry shortly"},
            headers={"Retry-After": "2"},
        )

    @app.exception_handler(FieldError)
    async def _field_error(_request: Request, err: FieldError) -> JSONResponse:
        detail = [{"loc": ["body", err.field], "msg": str(err), "type": "value_error"}]
        return JSONResponse(status_code=err.status, content={"detail": detail})

    for module in (
        health, goals, prompt_versions, tokens, imports, runs, groups, stream, ingest, metrics,
        captions, overrides, defaults, run_labels, exports, run_files, episodes, docs,
    ):  # fmt: skip
        app.include_router(module.router, prefix="/api")

    if (settings.frontend_dist / "index.html").is_file():
        app.mount("/", StaticFiles(directory=settings.frontend_dist, html=True), name="dashboard")
    else:

        @app.get("/", include_in_schema=False)
        def _no_frontend() -> HTMLResponse:
            return HTMLResponse(FRONTEND_MISSING)

    return app
