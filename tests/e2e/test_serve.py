"""`oni serve` as `make run` starts it: health, seeded data, the embedded LLM server and the demo
run, and no token in any log."""

import signal
import time
from pathlib import Path

import httpx
import pytest

from tests.support.backend_process import BackendProcess
from tests.support.dashboard_flow import run_flow
from tests.support.ports import free_port

DEMO_START_TIMEOUT_S = 120


def test_serve_health_seed_and_no_token_in_logs(tmp_path: Path) -> None:
    backend = BackendProcess(tmp_path, free_port(), "--no-llm", "--no-demo", ONI_LOG_LEVEL="debug")
    secret = backend.oni("token", "create", "--role", "admin", "--name", "e2e")
    assert secret.startswith("oni_")
    with backend:
        health = httpx.get(f"{backend.url}/api/health", timeout=5)
        assert health.status_code == 200
        assert health.json()["database"] == "sqlite"
        assert len(httpx.get(f"{backend.url}/api/goals").json()) == 3
        assert len(httpx.get(f"{backend.url}/api/prompt-versions").json()) == 6
        assert httpx.get(f"{backend.url}/api/runs").json()["items"] == []  # --no-demo

        auth = {"Authorization": f"Bearer {secret}"}
        created = httpx.post(
            f"{backend.url}/api/goals", json={"name": "e2e", "description": "d"}, headers=auth
        )
        assert created.status_code == 201

    output = backend.log()
    assert f"ONI Lab dashboard: http://127.0.0.1:{backend.port}/" in output
    assert "POST /api/goals" in output  # the access log ran, so it had the chance to leak
    assert secret not in output
    database_files = b"".join(p.read_bytes() for p in tmp_path.glob("oni.db*"))
    assert secret.encode() not in database_files


def test_serve_runs_the_embedded_llm_and_the_demo_run(tmp_path: Path) -> None:
    """`make run` without ONI_LLM_URL: the backend starts llama.cpp and a demo run that trains
    against it, and takes the LLM server down on SIGTERM."""
    llm_port = free_port()
    backend = BackendProcess(tmp_path, free_port(), ONI_LLM_PORT=str(llm_port))
    backend.env.pop("ONI_LLM_URL", None)
    llm_url = f"http://127.0.0.1:{llm_port}/v1"
    ready_line = f"ONI Lab LLM server: {llm_url} (SmolLM2-135M-Instruct, llama.cpp)"
    with backend:
        deadline = time.monotonic() + 90
        while ready_line not in backend.log():
            assert time.monotonic() < deadline, f"no LLM in 90 s:\n{backend.log()}"
            time.sleep(0.3)
        health = httpx.get(f"{backend.url}/api/health", timeout=5).json()
        assert health["llm_url"] == llm_url
        models = httpx.get(f"{llm_url}/models", timeout=5).json()
        assert models["data"][0]["id"] == "SmolLM2-135M-Instruct"

        (demo,) = httpx.get(f"{backend.url}/api/runs", timeout=5).json()["items"]
        assert (demo["name"], demo["llm_url"]) == ("demo", llm_url)
        deadline = time.monotonic() + DEMO_START_TIMEOUT_S
        while demo["status"] in ("queued", "starting") or demo["env_steps"] == 0:
            assert demo["status"] in ("queued", "starting", "running"), demo
            assert time.monotonic() < deadline, f"the demo run did not train:\n{demo}"
            time.sleep(0.5)
            demo = httpx.get(f"{backend.url}/api/runs/{demo['id']}", timeout=5).json()
        cancelled = httpx.post(
            f"{backend.url}/api/runs/{demo['id']}/cancel",
            headers=backend.token("automation"),
            timeout=10,
        )
        assert cancelled.json()["status"] == "cancelled", cancelled.text
        returncode = backend.stop()

    assert returncode == 128 + signal.SIGTERM, backend.log()
    # The backend waits for its child before exiting, so the port is already closed.
    with pytest.raises(httpx.TransportError):
        httpx.get(f"{llm_url}/models", timeout=2)


def test_the_api_docs_pages_need_no_internet(tmp_path: Path) -> None:
    """/api/docs (Swagger UI) and /api/redoc render in Chromium from the backend's own files."""
    backend = BackendProcess(tmp_path, free_port(), "--no-llm", "--no-demo")
    with backend:
        page = httpx.get(f"{backend.url}/api/docs", timeout=5)
        assert page.status_code == 200 and "cdn" not in page.text
        output = run_flow("api_docs", backend, tmp_path)
    assert "Swagger UI rendered the API" in output and "ReDoc rendered the API" in output
    assert "no request left the backend" in output
