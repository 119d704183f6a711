"""Fixtures: the databases (SQLite and the real PostgreSQL server) and API clients over them."""

import os
import subprocess
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text

from backend.app import create_app
from backend.settings import Settings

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
