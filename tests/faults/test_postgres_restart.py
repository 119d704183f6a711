"""PostgreSQL restarted (`pg_ctl restart -m fast`) under ingest load: a writer appends metric and
label records to a run dir while the trainer's real reporter ships them to a real `oni serve`;
afterwards SQL holds every row the files hold, once.

Not the shared server at 127.0.0.1:5432 (other tests use it): a throwaway cluster of its own,
initdb'd as the postgres user on a free port, removed afterwards."""

import contextlib
import json
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path

import pytest
from sqlalchemy import create_engine, func, select
from sqlalchemy.orm import Session

from backend.db.models import Goal, Label, PromptVersion, Run
from backend.services.tokens import create_token
from tests.support.backend_process import BackendProcess
from tests.support.ports import free_port
from tests.support.run_harness import expected_metric_counts, stored_metric_counts
from trainer.reporter.client import BackendLink
from trainer.reporter.reporter import Reporter

PG_BIN = Path("/usr/lib/postgresql/15/bin")
PG_TIMEOUT_S = 60
WRITE_S = 16  # of load; the restart comes in the middle of it
RESTART_AT_S = 6
REPLAY_TIMEOUT_S = 90


def _as_postgres(*command: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["runuser", "-u", "postgres", "--", *command],
        capture_output=True, text=True, timeout=PG_TIMEOUT_S, check=True,
    )  # fmt: skip


@pytest.fixture
def throwaway_postgres() -> Iterator[tuple[str, Path]]:
    """A cluster of this test's own: its URL and data directory."""
    if not (PG_BIN / "initdb").exists():
        pytest.fail(f"PostgreSQL 15 binaries are not in {PG_BIN}")
    root = Path(tempfile.mkdtemp(prefix="oni-pg-", dir="/tmp"))
    shutil.chown(root, "postgres", "postgres")
    data, port = root / "data", free_port()
    try:
        _as_postgres(str(PG_BIN / "initdb"), "-D", str(data), "-A", "trust", "-U", "postgres")
        options = f"-p {port} -k {root} -c listen_addresses=127.0.0.1"
        _as_postgres(str(PG_BIN / "pg_ctl"), "-D", str(data), "-l", str(root / "pg.log"),
                     "-o", options, "-w", "-t", str(PG_TIMEOUT_S), "start")  # fmt: skip
        yield f"postgresql+psycopg://postgres@127.0.0.1:{port}/postgres", data
    finally:
        with contextlib.suppress(subprocess.SubprocessError):
            _as_postgres(str(PG_BIN / "pg_ctl"), "-D", str(data), "-m", "immediate", "stop")
        shutil.rmtree(root, ignore_errors=True)


def _run_with_token(url: str, token_file: Path) -> int:
    """A run row (nothing behind it) and its run token, written where the reporter reads it."""
    engine = create_engine(url)
    with Session(engine) as session:
        version = session.scalar(
            select(PromptVersion.id).join(Goal)
            .where(Goal.name == "default", PromptVersion.kind == "label")
        )  # fmt: skip
        run = Run(name="load", task="score", method="retrieval", status="starting",
                  llm_model="test-model", prompt_version_id=version)  # fmt: skip
        session.add(run)
        session.flush()
        _token, secret = create_token(session, f"run-{run.id}", "run", run_id=run.id)
        session.commit()
        run_id = run.id
    engine.dispose()
    token_file.write_text(secret)
    return run_id


def _write_load(run_dir: Path, run_id: int, stop_at: float) -> int:
    """Metric and label records, appended as a trainer would, until ``stop_at``; labels written."""
    step = labels = 0
    with (run_dir / "metrics.jsonl").open("a") as metrics, \
         (run_dir / "labels.jsonl").open("a") as answers:  # fmt: skip
        while time.monotonic() < stop_at:
            for _ in range(100):
                step += 32
                record = {"env_step": step, "wall_time": time.time(), "reward": step % 7,
                          "fps": 500.0, "loss": 1 / step}  # fmt: skip
                metrics.write(json.dumps(record) + "\n")
            for _ in range(20):
                labels += 1
                answers.write(json.dumps({
                    "kind": "label", "caption": f"caption {labels}", "value": labels % 2,
                    "goal": "default", "prompt_sha256": "0" * 64, "model": "test-model",
                    "mode": "score", "status": "ok", "raw": "", "latency_s": 0.1,
                    "llm_calls": 1, "run_id": run_id, "created_at": datetime.now(UTC).isoformat(),
                }) + "\n")  # fmt: skip
            metrics.flush()
            answers.flush()
            time.sleep(0.05)
    return labels


def test_postgres_restarted_under_ingest_load_loses_and_doubles_nothing(
    tmp_path: Path, throwaway_postgres: tuple[str, Path]
) -> None:
    url, data = throwaway_postgres
    spool = tmp_path / "spool"
    spool.mkdir()
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_DATABASE_URL=url)
    with backend:
        run_id = _run_with_token(url, spool / "run-token")
        link = BackendLink(url=backend.url, run_id=run_id, token_file=str(spool / "run-token"))
        reporter = Reporter(spool, link, interval_s=0.2)
        reporter.start()
        started = time.monotonic()
        written: list[int] = []
        writer = threading.Thread(
            target=lambda: written.append(_write_load(spool, run_id, started + WRITE_S))
        )
        writer.start()
        time.sleep(RESTART_AT_S)
        sent_before = reporter.batches_sent
        # -l again: without it the restarted server would write to (and hold open) our pipe.
        _as_postgres(str(PG_BIN / "pg_ctl"), "-D", str(data), "-l", str(data.parent / "pg.log"),
                     "-m", "fast", "-w", "-t", str(PG_TIMEOUT_S), "restart")  # fmt: skip
        restarted = time.monotonic() - started
        writer.join(WRITE_S + 10)
        assert not writer.is_alive()
        assert reporter.close(REPLAY_TIMEOUT_S), "the reporter did not catch up"
        assert reporter.refused is None and reporter.batches_rejected == 0

    engine = create_engine(url)
    with engine.connect() as db:
        expected = expected_metric_counts(spool / "metrics.jsonl")
        stored = stored_metric_counts(db, run_id)
        assert stored == expected, {"missing": expected - stored, "doubled": stored - expected}
        stored_labels = db.scalar(select(func.count()).where(Label.run_id == run_id))
        assert stored_labels == written[0]
    engine.dispose()
    log = backend.log()
    print(
        f"\nPostgreSQL restarted at {restarted:.1f} s under load ({sent_before} batches before); "
        f"{reporter.batches_sent} batches, {sum(stored.values())} metric points and "
        f"{stored_labels} labels in SQL, as written; 503 answers meanwhile: {log.count(' 503 ')}"
    )
    # The outage is the server's state: a 503 to retry, never a 500.
    assert " 500 " not in log
