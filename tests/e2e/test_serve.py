"""`oni serve` as `make run` starts it: health, seeded data, and no token in any log."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

ONI = [sys.executable, "-m", "backend.cli"]


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_serve_health_seed_and_no_token_in_logs(tmp_path: Path) -> None:
    env = {**os.environ, "ONI_DATA_DIR": str(tmp_path), "ONI_LOG_LEVEL": "debug"}
    secret = subprocess.run(
        [*ONI, "token", "create", "--role", "admin", "--name", "e2e"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout.strip()
    assert secret.startswith("oni_")

    port = _free_port()
    log_path = tmp_path / "serve.log"
    with log_path.open("w") as log:
        server = subprocess.Popen(
            # The embedded LLM has its own test below; this one need not wait for it.
            [*ONI, "serve", "--port", str(port), "--no-llm"],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                health = httpx.get(f"{base}/api/health", timeout=2)
                break
            except httpx.TransportError:
                assert server.poll() is None, log_path.read_text()
                assert time.monotonic() < deadline, "server did not come up in 60 s"
                time.sleep(0.3)
        assert health.status_code == 200
        assert health.json()["database"] == "sqlite"
        assert len(httpx.get(f"{base}/api/goals").json()) == 3
        assert len(httpx.get(f"{base}/api/prompt-versions").json()) == 6

        auth = {"Authorization": f"Bearer {secret}"}
        created = httpx.post(
            f"{base}/api/goals", json={"name": "e2e", "description": "d"}, headers=auth
        )
        assert created.status_code == 201
    finally:
        server.terminate()
        server.wait(timeout=30)

    output = log_path.read_text()
    assert f"ONI Lab dashboard: http://127.0.0.1:{port}/" in output
    assert "POST /api/goals" in output  # the access log ran, so it had the chance to leak
    assert secret not in output
    database_files = b"".join(p.read_bytes() for p in tmp_path.glob("oni.db*"))
    assert secret.encode() not in database_files


def test_serve_runs_the_embedded_llm_and_stops_it_with_the_backend(tmp_path: Path) -> None:
    """`make run` without ONI_LLM_URL: the backend starts llama.cpp and takes it down on SIGTERM."""
    port, llm_port = _free_port(), _free_port()
    env = {**os.environ, "ONI_DATA_DIR": str(tmp_path), "ONI_LLM_PORT": str(llm_port)}
    env.pop("ONI_LLM_URL", None)
    llm_url = f"http://127.0.0.1:{llm_port}/v1"
    ready_line = f"ONI Lab LLM server: {llm_url} (SmolLM2-135M-Instruct, llama.cpp)"
    log_path = tmp_path / "serve.log"
    with log_path.open("w") as log:
        server = subprocess.Popen(
            [*ONI, "serve", "--port", str(port)], env=env, stdout=log, stderr=subprocess.STDOUT
        )
    try:
        deadline = time.monotonic() + 90
        while ready_line not in log_path.read_text():
            assert server.poll() is None, log_path.read_text()
            assert time.monotonic() < deadline, f"no LLM in 90 s:\n{log_path.read_text()}"
            time.sleep(0.3)
        health = httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=5).json()
        assert health["llm_url"] == llm_url
        models = httpx.get(f"{llm_url}/models", timeout=5).json()
        assert models["data"][0]["id"] == "SmolLM2-135M-Instruct"
    finally:
        server.send_signal(signal.SIGTERM)
        returncode = server.wait(timeout=30)

    assert returncode == 128 + signal.SIGTERM, log_path.read_text()
    # The backend waits for its child before exiting, so the port is already closed.
    with pytest.raises(httpx.TransportError):
        httpx.get(f"{llm_url}/models", timeout=2)
