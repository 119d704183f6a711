"""The LLM server killed for 60 s and started again on the same port, mid-run (a reliability rule):
training goes on at its pace, the annotator's breaker opens and it reconnects by itself, labels
resume, and the run does not fail. The FPS before, during and after the outage is printed (and
kept in docs/reliability.md). The one long test of tests/faults/."""

import statistics
import time
from datetime import datetime
from pathlib import Path

import httpx
from sqlalchemy import select

from backend.db.models import Event, Metric
from tests.support.backend_process import BackendProcess
from tests.support.llm import LLM_READY_TIMEOUT_S
from tests.support.ports import free_port
from tests.support.run_harness import launch, records, run_dir, sqlite_engine, wait_for
from trainer.llm_server import ServerProcess, start_embedded_server

OUTAGE_S = 60
PHASE_S = 25  # of training with a live server before the outage, and after it


def _start_llm(log_dir: Path, port: int) -> ServerProcess:
    server = start_embedded_server(log_dir / f"llm-{time.monotonic_ns()}.log", port=port)
    server.wait_until_ready(LLM_READY_TIMEOUT_S)
    return server


def _mean_fps(points: list[tuple[float, float]], start: float, end: float) -> float:
    values = [fps for wall, fps in points if start <= wall < end]
    assert values, f"no fps point between {start} and {end}"
    return statistics.fmean(values)


def test_training_goes_on_through_a_60_s_llm_outage(tmp_path: Path) -> None:
    port = free_port()
    llm = _start_llm(tmp_path, port)
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_LLM_URL=llm.url)
    try:
        with backend:
            headers = backend.token("automation")
            run_id = launch(backend, headers, steps=5_000_000)  # stopped by cancel below
            train = run_dir(tmp_path, run_id) / "train"

            def labelled(_run: dict) -> bool:
                path = train / "labels.jsonl"
                return path.exists() and any(r["status"] == "ok" for r in records(path))

            wait_for(backend, run_id, labelled, "the first labels")
            time.sleep(PHASE_S)
            llm.process.kill()  # SIGKILL: requests in flight are cut
            llm.process.wait(timeout=10)
            down = time.time()
            time.sleep(OUTAGE_S)
            run = httpx.get(f"{backend.url}/api/runs/{run_id}", timeout=10).json()
            assert run["status"] == "running", run
            llm = _start_llm(tmp_path, port)
            up = time.time()

            def relabelled(_run: dict) -> bool:
                return any(
                    r["status"] == "ok" and datetime.fromisoformat(r["created_at"]).timestamp() > up
                    for r in records(train / "labels.jsonl")
                )

            wait_for(backend, run_id, relabelled, "labels from the restarted server", 120)
            time.sleep(PHASE_S)
            assert httpx.get(f"{backend.url}/api/runs/{run_id}").json()["status"] == "running"
            cancel = httpx.post(f"{backend.url}/api/runs/{run_id}/cancel", headers=headers)
            assert cancel.status_code == 200, cancel.text
            final = wait_for(
                backend, run_id, lambda r: r["status"] not in ("running", "starting"),
                "the cancel", 60, allow_failed=True,
            )  # fmt: skip
            assert final["status"] == "cancelled", final
    finally:
        llm.stop()

    engine = sqlite_engine(tmp_path)
    with engine.connect() as db:
        query = select(Metric.wall_time, Metric.value).where(
            Metric.run_id == run_id, Metric.key == "fps"
        )
        fps = [(wall, value) for wall, value in db.execute(query)]
        kinds = set(db.scalars(select(Event.kind).where(Event.run_id == run_id)))
    engine.dispose()
    assert {"annotator_breaker_opened", "annotator_breaker_closed"} <= kinds, kinds
    before = _mean_fps(fps, down - PHASE_S, down)
    during = _mean_fps(fps, down + 5, up)  # after the in-flight requests have timed out
    after = _mean_fps(fps, up + 5, time.time())
    print(
        f"\nfps before {before:.0f}, during the {OUTAGE_S} s outage {during:.0f}, after {after:.0f}"
    )
    # Training never waits on the LLM: the outage does not slow it down.
    assert during >= 0.8 * before, (before, during, after)
