"""The run page's episode viewer in a real browser (Debian's Chromium driven by playwright-core)
against a real `oni serve`: a real short standalone `oni train` records episodes, `oni eval`
plays its checkpoint and records more, `oni import` makes it a run of the backend (records and
files), and frontend/e2e/watch_episode.mjs plays the episodes back."""

import os
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from tests.support.backend_process import BackendProcess
from tests.support.dashboard_flow import require_browser, run_flow
from tests.support.ports import free_port

ONI = [sys.executable, "-m", "backend.cli"]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}
SHORT = ["--max-episode-steps", "60"]


@pytest.fixture(autouse=True)
def _browser_ready() -> None:
    require_browser()


def _oni(*args: str, timeout: float) -> str:
    done = subprocess.run(
        [*ONI, *args], env=ENV, capture_output=True, text=True, timeout=timeout
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done.stdout


def test_import_a_standalone_run_and_watch_its_training_and_eval_episodes(tmp_path: Path) -> None:
    out = tmp_path / "standalone"
    _oni(
        "train", "--out", str(out), "--steps", "1000", "--preset", "small", "--workers", "1",
        "--method", "retrieval", "--label-source", "scripted", "--save-every-sec", "5", *SHORT,
        "--trace-every", "1",
        timeout=300,
    )  # fmt: skip
    evaluated = _oni("eval", "--run", str(out), "--episodes", "1", *SHORT, timeout=120)
    assert "eval-000001" in evaluated, evaluated

    backend = BackendProcess(tmp_path, free_port(), "--no-demo")
    with backend:
        admin = backend.token("admin")
        token = admin["Authorization"].removeprefix("Bearer ")
        token_file = tmp_path / "admin.token"
        token_file.write_text(token)
        imported = _oni(
            "import", str(out), "--url", backend.url, "--token-file", str(token_file), timeout=120
        )  # fmt: skip
        run_id = int(imported.split(" is run ")[1].split()[0])
        run = httpx.get(f"{backend.url}/api/runs/{run_id}", timeout=10).json()
        assert run["status"] == "succeeded" and run["env_steps"] >= 1000, run
        output = run_flow("watch_episode", backend, tmp_path, str(run_id), token=token)
        assert "EPISODE_WATCHED" in output, output
