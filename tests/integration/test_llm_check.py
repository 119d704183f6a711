"""A launch asks the LLM server it names whether it serves the run's model, against the real
embedded llama.cpp server: a wrong model name or a dead server is a 422 naming the field, with
nothing written; a server that does not answer in time is busy, not down, and the launch goes
ahead. ``/api/health`` says the same."""

import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend.app import create_app
from backend.db.models import Event, Run
from backend.services.jobs import trainer_command
from tests.support.api import issue_token
from tests.support.databases import make_settings
from tests.support.ports import free_port
from trainer.llm_server import ServerProcess

LAUNCH = {"task": "score", "method": "retrieval", "label_source": "llm"}


@pytest.fixture
def llm_client(sqlite_url: str, tmp_path: Path, llm_server: ServerProcess) -> Iterator[TestClient]:
    settings = make_settings(
        sqlite_url, tmp_path, llm_url=llm_server.url, llm_model=llm_server.model,
        llm_probe_timeout_s=1.0,
    )  # fmt: skip
    with TestClient(create_app(settings)) as client:
        yield client


@pytest.fixture
def silent_url() -> Iterator[str]:
    """A server that accepts connections and never answers: llama.cpp behind a long queue."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen(16)
        yield f"http://127.0.0.1:{sock.getsockname()[1]}/v1"


def _runs(client: TestClient) -> int:
    with client.app.state.session_factory() as session:
        return session.scalar(select(func.count()).select_from(Run)) or 0


def _refused(response, field: str) -> str:  # type: ignore[no-untyped-def]
    assert response.status_code == 422, response.text
    (error,) = response.json()["detail"]
    assert error["loc"][-1] == field, error
    return error["msg"]


def test_a_launch_is_checked_against_the_real_server(
    llm_client: TestClient, llm_server: ServerProcess, silent_url: str
) -> None:
    client = llm_client
    headers = issue_token(client, "automation")
    message = _refused(
        client.post("/api/runs", json={**LAUNCH, "llm_model": "gpt-5"}, headers=headers),
        "llm_model",
    )
    assert "'gpt-5'" in message and repr(llm_server.model) in message
    dead = f"http://127.0.0.1:{free_port()}/v1"
    message = _refused(
        client.post("/api/runs", json={**LAUNCH, "llm_url": dead}, headers=headers), "llm_url"
    )
    assert dead in message and "does not answer" in message
    assert _runs(client) == 0  # a refusal writes nothing

    launched = client.post("/api/runs", json=LAUNCH, headers=headers)
    assert launched.status_code == 201, launched.text
    run = launched.json()["runs"][0]
    assert run["llm_model"] == llm_server.model
    # Left out, the mode is what the server serves well: llama.cpp on a CPU, score mode.
    assert run["config"]["llm_mode"] == "score"
    # Except for ranking, whose pairs only generate mode answers.
    ranked = client.post("/api/runs", json={**LAUNCH, "method": "ranking"}, headers=headers)
    assert ranked.status_code == 201, ranked.text
    assert ranked.json()["runs"][0]["config"]["llm_mode"] == "generate"
    defaults = client.get("/api/defaults").json()
    assert defaults["llm_mode"] == "score" and "llama.cpp" in defaults["llm_mode_why"]
    generate = {**LAUNCH, "llm_mode": "generate", "llm_max_tokens": 256}
    run = client.post("/api/runs", json=generate, headers=headers).json()["runs"][0]
    with client.app.state.session_factory() as session:
        command = trainer_command(session.get(Run, run["id"]), client.app.state.settings, None)
    assert command[command.index("--llm-mode") + 1] == "generate"
    assert command[command.index("--llm-max-tokens") + 1] == "256"
    too_long = {**generate, "llm_max_tokens": 10**6}
    _refused(client.post("/api/runs", json=too_long, headers=headers), "llm_max_tokens")

    busy = client.post("/api/runs", json={**LAUNCH, "llm_url": silent_url}, headers=headers)
    assert busy.status_code == 201, busy.text
    run_id = busy.json()["runs"][0]["id"]
    with client.app.state.session_factory() as session:
        busy = select(Event.message).where(Event.run_id == run_id, Event.kind == "llm_busy")
        said = session.scalars(busy).all()
    assert len(said) == 1 and "model not checked" in said[0]

    # A scripted run needs no server: not asked, whatever the URL.
    scripted = {**LAUNCH, "label_source": "scripted", "llm_url": dead}
    assert client.post("/api/runs", json=scripted, headers=headers).status_code == 201


def test_health_reports_the_llm_server(
    llm_client: TestClient, llm_server: ServerProcess, sqlite_url: str, tmp_path: Path,
    silent_url: str,
) -> None:  # fmt: skip
    llm = llm_client.get("/api/health").json()["llm"]
    assert llm["state"] == "ok" and llm_server.model in llm["models"]
    for url, state in ((f"http://127.0.0.1:{free_port()}/v1", "down"), (silent_url, "busy")):
        settings = make_settings(sqlite_url, tmp_path / state, llm_url=url, llm_probe_timeout_s=0.5)
        with TestClient(create_app(settings)) as client:
            health = client.get("/api/health")
            assert health.status_code == 200
            assert health.json()["llm"]["state"] == state, health.json()
            # The backend's own server may still be loading its model: its runs wait for it.
            headers = issue_token(client, "automation")
            launched = client.post("/api/runs", json=LAUNCH, headers=headers)
            assert launched.status_code == 201, launched.text
            with client.app.state.session_factory() as session:
                kinds = session.scalars(select(Event.kind)).all()
            assert f"llm_{state}" in kinds
            # Not asked in time, not the embedded server's port: the paper's mode.
            assert launched.json()["runs"][0]["config"]["llm_mode"] == "generate"
            assert client.get("/api/defaults").json()["llm_mode"] == "generate"
    with TestClient(create_app(make_settings(sqlite_url, tmp_path / "none"))) as client:
        assert client.get("/api/health").json()["llm"] is None
