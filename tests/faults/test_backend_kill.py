"""The backend killed (SIGKILL: no shutdown at all) and restarted during a run: the trainer spools
to its files meanwhile and replays; afterwards SQL holds exactly what the trainer produced, every
metric point and every answer once (no gap, no duplicate)."""

import time
from pathlib import Path

from sqlalchemy import func, select

from backend.db.models import Event, Label
from tests.support.backend_process import BackendProcess
from tests.support.ports import free_port
from tests.support.run_harness import (
    expected_metric_counts,
    launch,
    records,
    run_dir,
    sqlite_engine,
    stored_metric_counts,
    wait_for,
)
from trainer.llm_server import ServerProcess

OUTAGE_S = 8  # longer than the reporter's 2 s interval: several batches wait in the spool


def test_a_backend_killed_mid_run_loses_and_doubles_nothing(
    tmp_path: Path, llm_server: ServerProcess
) -> None:
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_LLM_URL=llm_server.url)
    with backend:
        run_id = launch(backend, backend.token("automation"), steps=12_000)
        wait_for(backend, run_id, lambda r: r["env_steps"] > 0, "the run to report")
        assert backend.process is not None
        backend.process.kill()  # SIGKILL: no lifespan shutdown, no flush, connections cut
        backend.process.wait(timeout=10)
        train = run_dir(tmp_path, run_id) / "train"
        during = (train / "metrics.jsonl").stat().st_size
        time.sleep(OUTAGE_S)
        grown = (train / "metrics.jsonl").stat().st_size - during
        backend.start()
        wait_for(backend, run_id, lambda r: r["status"] == "succeeded", "the run to finish")

    engine = sqlite_engine(tmp_path)
    with engine.connect() as db:
        expected = expected_metric_counts(train / "metrics.jsonl")
        stored = stored_metric_counts(db, run_id)
        assert stored == expected, {
            "missing": expected - stored, "doubled": stored - expected,
        }  # fmt: skip
        answers = [r for r in records(train / "labels.jsonl") if r["status"] != "rejected"]
        stored_labels = db.scalar(select(func.count()).where(Label.run_id == run_id))
        assert answers and stored_labels == len(answers)
        submitted = db.scalar(
            select(func.count()).where(Event.run_id == run_id, Event.kind == "submitted")
        )
        assert submitted == 1  # adopted by the new backend, never started twice
    engine.dispose()
    assert grown > 0  # the trainer kept writing while the backend was gone
    print(
        f"\nbackend SIGKILLed for {OUTAGE_S} s: {grown} bytes of metrics spooled meanwhile; "
        f"{sum(stored.values())} metric points and {stored_labels} labels in SQL, as in the files"
    )
