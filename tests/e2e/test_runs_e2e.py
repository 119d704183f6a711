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
from sqlalchemy import create_engine, func, select

from backend.db.models import Event, Label, Metric
from tests.backend_process import BackendProcess
from tests.conftest import free_port
from trainer.llm_server import ServerProcess
from trainer.reporter.reporter import metric_points

RUN_TIMEOUT_S = 240
LAUNCH = {
    "task": "score", "method": "retrieval", "steps": 12000, "workers": 1,
    "label_source": "llm", "llm_mode": "score", "seeds": [0],
}  # fmt: skip


def _wait_for(backend: BackendProcess, run_id: int, done: Any, what: str) -> dict[str, Any]:
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while True:
        run = httpx.get(f"{backend.url}/api/runs/{run_id}", timeout=10).json()
        if done(run):
            return run
        assert run["status"] not in ("failed", "cancelled"), _explain(backend, run_id, run)
        assert time.monotonic() < deadline, f"timed out waiting for {what}: {run}"
        time.sleep(0.5)


def _explain(backend: BackendProcess, run_id: int, run: dict[str, Any]) -> str:
    log = httpx.get(f"{backend.url}/api/runs/{run_id}/log", params={"lines": 60}, timeout=10)
    return f"{run}\n--- train.log ---\n" + "\n".join(log.json()["lines"])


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


def _records(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_a_run_through_the_api_and_a_warm_start(tmp_path: Path, llm_server: ServerProcess) -> None:
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_LLM_URL=llm_server.url)
    with backend:
        headers = backend.token("automation")
        launched = httpx.post(f"{backend.url}/api/runs", json=LAUNCH, headers=headers, timeout=10)
        assert launched.status_code == 201, launched.text
        run_a = launched.json()["runs"][0]["id"]
        _wait_for(backend, run_a, lambda r: r["env_steps"] > 0, "run A to report")

        backend.stop()  # the trainer goes on; its reporter spools until the backend is back
        time.sleep(3)
        backend.start()
        assert httpx.get(f"{backend.url}/api/runs/{run_a}").json()["status"] == "running"

        live = _follow_stream(backend, run_a)
        assert live["metrics"] > 0 and live["status"] >= 1, live

        warm = httpx.post(
            f"{backend.url}/api/runs", json={**LAUNCH, "warm_start": True}, headers=headers
        )
        run_b = warm.json()["runs"][0]["id"]
        _wait_for(backend, run_b, lambda r: r["status"] == "succeeded", "run B to finish")

    engine = create_engine(f"sqlite:///{tmp_path / 'oni.db'}")
    with engine.connect() as db:
        train_a = tmp_path / "runs" / str(run_a) / "train"
        # Metrics: each point the trainer wrote is in SQL exactly once, restart or not.
        expected = Counter(p["key"] for r in _records(train_a / "metrics.jsonl")
                           for p in metric_points(r))  # fmt: skip
        stored = Counter(dict(db.execute(
            select(Metric.key, func.count()).where(Metric.run_id == run_a).group_by(Metric.key)
        ).all()))  # fmt: skip
        assert stored == expected and stored["fps"] > 0

        # Labels: every answer of the annotator, once.
        answers = [r for r in _records(train_a / "labels.jsonl") if r["status"] != "rejected"]
        labelled_a = {r["caption"] for r in answers if r["status"] == "ok"}
        stored_labels = db.scalar(select(func.count()).where(Label.run_id == run_a))
        assert len(labelled_a) > 0 and stored_labels == len(answers)

        submitted = db.scalar(
            select(func.count()).where(Event.run_id == run_a, Event.kind == "submitted")
        )
        assert submitted == 1  # adopted after the restart, never started twice

        # Run B began with run A's labels and never sent one of those captions to the LLM.
        warm_start = db.scalar(
            select(func.max(Metric.value)).where(
                Metric.run_id == run_b, Metric.key == "oni_annotator_warm_start_labels"
            )
        )
        assert warm_start == len(labelled_a)
        train_b = tmp_path / "runs" / str(run_b) / "train"
        asked_b = {r["caption"] for r in _records(train_b / "labels.jsonl") if r["llm_calls"] > 0}
        assert not asked_b & labelled_a
    engine.dispose()
