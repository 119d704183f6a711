"""What the fault, end-to-end and security tests share: a run launched through a real `oni serve`,
waited on under a deadline, and what its run dir and SQL hold afterwards."""

import json
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
from sqlalchemy import create_engine, func, select

from backend.db.models import Label, Metric
from tests.support.backend_process import BackendProcess
from trainer.reporter.reporter import metric_points

RUN_TIMEOUT_S = 300
LAUNCH = {
    "task": "score", "method": "retrieval", "workers": 1, "label_source": "llm",
    "llm_mode": "score", "seeds": [0],
}  # fmt: skip


def launch(backend: BackendProcess, headers: dict[str, str], **fields: Any) -> int:
    response = httpx.post(
        f"{backend.url}/api/runs", json={**LAUNCH, **fields}, headers=headers, timeout=10
    )
    assert response.status_code == 201, response.text
    return response.json()["runs"][0]["id"]


def wait_for(
    backend: BackendProcess,
    run_id: int,
    done: Callable[[dict[str, Any]], bool],
    what: str,
    timeout_s: float = RUN_TIMEOUT_S,
    allow_failed: bool = False,
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            run = httpx.get(f"{backend.url}/api/runs/{run_id}", timeout=10).json()
        except httpx.TransportError:
            run = {"status": "backend unreachable"}
        if done(run):
            return run
        if not allow_failed:
            assert run["status"] not in ("failed", "cancelled"), explain(backend, run_id, run)
        assert time.monotonic() < deadline, f"timed out waiting for {what}: {run}"
        time.sleep(0.5)


def explain(backend: BackendProcess, run_id: int, run: dict[str, Any]) -> str:
    log = httpx.get(f"{backend.url}/api/runs/{run_id}/log", params={"lines": 80}, timeout=10)
    return f"{run}\n--- train.log ---\n" + "\n".join(log.json()["lines"])


def run_dir(data_dir: Path, run_id: int) -> Path:
    return data_dir / "runs" / str(run_id)


def records(path: Path, start: int = 0) -> list[dict[str, Any]]:
    """The whole lines of a jsonl file from byte ``start``."""
    with path.open("rb") as f:
        f.seek(start)
        data = f.read()
    return [json.loads(line) for line in data.split(b"\n")[:-1] if line.strip()]


def trainer_pid(job_dir: Path) -> int:
    """The trainer's main python process: the child of the sh wrapper whose pid (the process
    group) is in ``job.pid``."""
    group = int((job_dir / "job.pid").read_text().split(":")[0])
    children = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            # The command name (field 2) may hold spaces; the parent pid follows its ")".
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue  # a process that ended meanwhile
        if ppid == group:
            children.append(int(stat.parent.name))
    assert len(children) == 1, f"the wrapper {group} has children {children}"
    return children[0]


def sqlite_engine(data_dir: Path):  # noqa: ANN201 (an Engine; closed by the caller)
    return create_engine(f"sqlite:///{data_dir / 'oni.db'}")


def stored_metric_counts(db: Any, run_id: int) -> Counter[tuple[str, int]]:
    rows = db.execute(
        select(Metric.key, Metric.env_step, func.count())
        .where(Metric.run_id == run_id)
        .group_by(Metric.key, Metric.env_step)
    ).all()
    return Counter({(key, step): n for key, step, n in rows})


def expected_metric_counts(metrics_file: Path) -> Counter[tuple[str, int]]:
    return Counter((p["key"], p["env_step"]) for r in records(metrics_file)
                   for p in metric_points(r))  # fmt: skip


def stored_labels(db: Any, run_id: int) -> dict[str, float | None]:
    from backend.db.models import Caption

    rows = db.execute(
        select(Caption.text, Label.value).join(Caption).where(Label.run_id == run_id)
    ).all()
    return dict(rows)


def metric_max(db: Any, run_id: int, key: str) -> float | None:
    query = select(func.max(Metric.value)).where(Metric.run_id == run_id, Metric.key == key)
    return db.scalar(query)
