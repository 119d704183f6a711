"""The run page's episode viewer in a real browser (Debian's Chromium driven by playwright-core)
against a real `oni serve`: a real short `oni train` records episodes, `oni eval` plays its
checkpoint and records more, and frontend/e2e/watch_episode.mjs plays them back."""

import os
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from backend.db.models import Run
from tests.backend_process import BackendProcess
from tests.conftest import free_port
from tests.dashboard_flow import require_browser, run_flow
from tests.run_harness import sqlite_engine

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


def test_watch_a_recorded_training_and_eval_episode(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    out = run_dir / "train"  # where the backend's own runs train (backend.services.jobs)
    _oni(
        "train", "--out", str(out), "--steps", "1000", "--preset", "small", "--workers", "1",
        "--method", "retrieval", "--label-source", "scripted", "--save-every-sec", "5", *SHORT,
        timeout=300,
    )  # fmt: skip
    evaluated = _oni("eval", "--run", str(out), "--episodes", "1", *SHORT, timeout=120)
    assert "eval-000001" in evaluated, evaluated

    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_SUPERVISE="false")
    with backend:
        admin = backend.token("admin")
        body = {"task": "score", "method": "retrieval", "seeds": [0], "label_source": "none"}
        launched = httpx.post(f"{backend.url}/api/runs", json=body, headers=admin, timeout=10)
        assert launched.status_code == 201, launched.text
        run_id = launched.json()["runs"][0]["id"]
        engine = sqlite_engine(tmp_path)
        with engine.begin() as db:  # the row now points at the run trained above
            db.execute(Run.__table__.update().where(Run.id == run_id).values(run_dir=str(run_dir)))
        engine.dispose()
        token = admin["Authorization"].removeprefix("Bearer ")
        output = run_flow("watch_episode", backend, tmp_path, str(run_id), token=token)
        assert "EPISODE_WATCHED" in output, output
