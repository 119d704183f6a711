"""Shared fixtures: databases (SQLite and the real PostgreSQL server) and API clients."""

import os
import socket
import subprocess
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text

from backend.app import create_app
from backend.db.session import make_session_factory
from backend.services.tokens import create_token
from backend.settings import Settings
from tests.slurm_cluster import slurm_cluster  # noqa: F401  (a session fixture)
from trainer.llm_server import LLMServerError, ServerProcess, start_embedded_server

LLM_READY_TIMEOUT_S = 120

POSTGRES_URL = os.environ.get(
    "ONI_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)


def _postgres_reachable() -> bool:
    engine = create_engine(POSTGRES_URL, connect_args={"connect_timeout": 3})
    try:
        with engine.connect():
            return True
    except Exception:
        return False
    finally:
        engine.dispose()


def _start_postgres() -> None:
    """These machines run PostgreSQL before the session; start it again if it stopped."""
    versions = sorted(os.listdir("/etc/postgresql")) if os.path.isdir("/etc/postgresql") else []
    if not versions:
        return
    subprocess.run(
        ["pg_ctlcluster", "--skip-systemctl-redirect", versions[-1], "main", "start"],
        check=False,
        timeout=60,
        capture_output=True,
    )
    for _ in range(30):
        if _postgres_reachable():
            return
        time.sleep(1)


@pytest.fixture(scope="session")
def postgres_server() -> str:
    if not _postgres_reachable():
        _start_postgres()
    if not _postgres_reachable():
        pytest.fail(f"PostgreSQL is not reachable at {POSTGRES_URL} (set ONI_TEST_POSTGRES_URL)")
    return POSTGRES_URL


@pytest.fixture
def postgres_url(postgres_server: str) -> Iterator[str]:
    """A fresh, empty schema on the real server; dropped afterwards."""
    schema = f"oni_test_{uuid.uuid4().hex[:12]}"
    admin = create_engine(postgres_server)
    with admin.begin() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    try:
        yield f"{postgres_server}?options=-csearch_path%3D{schema}"
    finally:
        with admin.begin() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


@pytest.fixture
def sqlite_url(tmp_path: Path) -> str:
    return f"sqlite:///{tmp_path / 'oni.db'}"


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def database_url(request: pytest.FixtureRequest) -> str:
    return request.getfixturevalue(f"{request.param}_url")


def make_settings(database_url: str, tmp_path: Path, **overrides: object) -> Settings:
    """Test settings: the run supervisor is off (tests tick it themselves), so launching a run
    through the API does not start a trainer unless a test asks for one."""
    fields: dict[str, object] = {
        "database_url": database_url, "data_dir": tmp_path,
        "frontend_dist": tmp_path / "no-frontend", "supervise": False,
    }  # fmt: skip
    return Settings(**{**fields, **overrides})


@pytest.fixture
def client(database_url: str, tmp_path: Path) -> Iterator[TestClient]:
    with TestClient(create_app(make_settings(database_url, tmp_path))) as test_client:
        yield test_client


@pytest.fixture
def sqlite_client(sqlite_url: str, tmp_path: Path) -> Iterator[TestClient]:
    with TestClient(create_app(make_settings(sqlite_url, tmp_path))) as test_client:
        yield test_client


def _issue_token(test_client: TestClient, role: str) -> dict[str, str]:
    with make_session_factory(test_client.app.state.engine)() as session:
        _token, secret = create_token(session, f"test-{role}", role)
        session.commit()
    return {"Authorization": f"Bearer {secret}"}


@pytest.fixture
def admin_headers(sqlite_client: TestClient) -> dict[str, str]:
    return _issue_token(sqlite_client, "admin")


@pytest.fixture
def automation_headers(sqlite_client: TestClient) -> dict[str, str]:
    return _issue_token(sqlite_client, "automation")


def create_run_row(test_client: TestClient, **fields: object) -> tuple[int, dict[str, str]]:
    """A run row (no process behind it) and the headers of its own run token, for tests of the
    trainer-facing endpoints. The run pins goal default's newest label prompt unless told."""

    from backend.db.models import Run
    from backend.services.prompts import production_version

    with make_session_factory(test_client.app.state.engine)() as session:
        if "prompt_version_id" not in fields:
            fields["prompt_version_id"] = production_version(session, "default", "label").id
        defaults: dict[str, object] = {
            "name": "test-run", "task": "score", "method": "retrieval", "status": "starting",
            "llm_model": "test-model",
        }  # fmt: skip
        run = Run(**{**defaults, **fields})
        session.add(run)
        session.flush()
        _token, secret = create_token(session, f"run-{run.id}", "run", run_id=run.id)
        session.commit()
        return run.id, {"Authorization": f"Bearer {secret}"}


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="session")
def llm_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    """The real embedded llama.cpp server (SmolLM2), once per session: `.url` ends in /v1."""
    log_path = tmp_path_factory.mktemp("llm-server") / "llm-server.log"
    try:
        server = start_embedded_server(log_path, port=free_port())
    except LLMServerError as err:
        # Fail, not skip: `make install` provides the server, so its absence is a bug.
        pytest.fail(f"embedded LLM server cannot start: {err}")
    try:
        try:
            server.wait_until_ready(LLM_READY_TIMEOUT_S)
        except (RuntimeError, TimeoutError) as err:
            pytest.fail(f"{err}\n--- {log_path} ---\n{server.log_tail(60)}")
        _warm_up(server, log_path.parent / "warm-up.jsonl")
        yield server
    finally:
        server.stop()


def _warm_up(server: ServerProcess, sink: Path) -> None:
    """One label request first: llama.cpp's first prompt pays for the shared template prefix
    (~7 s here), which would otherwise eat much of a short run's annotation time."""
    import asyncio

    from trainer.annotator.annotator import Annotator, AnnotatorConfig
    from trainer.annotator.sink import JsonlLabelSink

    config = AnnotatorConfig(url=server.url, model=server.model, mode="score")
    annotator = Annotator(config, JsonlLabelSink(sink), lambda _records: None)

    async def run() -> None:
        task = asyncio.create_task(annotator.run())
        annotator.offer({"Welcome to NetHack!": 1})
        for _ in range(1200):
            if annotator.stats.labelled + annotator.stats.parse_failures:
                break
            await asyncio.sleep(0.05)
        annotator.stop()
        await task

    asyncio.run(run())
