"""A run's whole life through the API, on the real pieces: `oni serve` (SQLite, local scheduler)
with the embedded llama.cpp server, a real `oni train` process, the reporter.

Run A is launched through the REST API, survives a backend restart mid-run (adopted, not started
again; the reporter spools meanwhile), and is followed live over SSE to the end. Afterwards SQL
holds exactly what the trainer wrote: every metric point once, every label once. Run B starts warm
from run A's labels and never asks the LLM about any of them.
"""

import json
import time
from collections import Counter
from pathlib import Path
from typing import Any

import httpx
from sqlalchemy import func, select

from backend.db.models import Event, Label
from tests.support.backend_process import BackendProcess
from tests.support.ports import free_port
from tests.support.run_harness import (
    RUN_TIMEOUT_S,
    expected_metric_counts,
    launch,
    metric_max,
    records,
    run_dir,
    sqlite_engine,
    stored_metric_counts,
    wait_for,
)
from trainer.llm_server import ServerProcess

RUN_STEPS = 12000
# Run A must outlive the backend's restart (its stream afterwards is what is checked): at the
# ~290 env steps/s of a loaded 2-core machine, 12k steps ended during a 32 s restart.
RUN_A_STEPS = 3 * RUN_STEPS


def _follow_stream(backend: BackendProcess, run_id: int) -> Counter[str]:
    """SSE messages by event name, until the stream ends with the run."""
    events: Counter[str] = Counter()
    last_status: dict[str, Any] = {}
    timeout = httpx.Timeout(10, read=RUN_TIMEOUT_S)
    with httpx.stream("GET", f"{backend.url}/api/runs/{run_id}/stream", timeout=timeout) as s:
        name = None
        for line in s.iter_lines():
            if line.startswith("event: "):
                name = line.removeprefix("event: ")
                events[name] += 1
            elif line.startswith("data: ") and name == "status":
                last_status = json.loads(line.removeprefix("data: "))
    assert last_status.get("status") == "succeeded", last_status
    return events


def test_a_run_through_the_api_and_a_warm_start(tmp_path: Path, llm_server: ServerProcess) -> None:
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_LLM_URL=llm_server.url)
    with backend:
        headers = backend.token("automation")
        run_a = launch(backend, headers, steps=RUN_A_STEPS)
        wait_for(backend, run_a, lambda r: r["env_steps"] > 0, "run A to report")

        backend.stop()  # the trainer goes on; its reporter spools until the backend is back
        time.sleep(3)
        backend.start()
        assert httpx.get(f"{backend.url}/api/runs/{run_a}").json()["status"] == "running"

        live = _follow_stream(backend, run_a)
        assert live["metrics"] > 0 and live["status"] >= 1, live

        run_b = launch(backend, headers, steps=RUN_STEPS, warm_start=True)
        wait_for(backend, run_b, lambda r: r["status"] == "succeeded", "run B to finish")

    engine = sqlite_engine(tmp_path)
    with engine.connect() as db:
        train_a = run_dir(tmp_path, run_a) / "train"
        # Metrics: each point the trainer wrote is in SQL exactly once, restart or not.
        stored = stored_metric_counts(db, run_a)
        assert stored == expected_metric_counts(train_a / "metrics.jsonl")
        assert any(key == "fps" for key, _step in stored)

        # Labels: every answer of the annotator, once.
        answers = [r for r in records(train_a / "labels.jsonl") if r["status"] != "rejected"]
        labelled_a = {r["caption"] for r in answers if r["status"] == "ok"}
        stored_labels = db.scalar(select(func.count()).where(Label.run_id == run_a))
        assert len(labelled_a) > 0 and stored_labels == len(answers)

        submitted = db.scalar(
            select(func.count()).where(Event.run_id == run_a, Event.kind == "submitted")
        )
        assert submitted == 1  # adopted after the restart, never started twice

        # Run B began with run A's labels and never sent one of those captions to the LLM.
        assert metric_max(db, run_b, "oni_annotator_warm_start_labels") == len(labelled_a)
        train_b = run_dir(tmp_path, run_b) / "train"
        asked_b = {r["caption"] for r in records(train_b / "labels.jsonl") if r["llm_calls"] > 0}
        assert not asked_b & labelled_a
    engine.dispose()
