"""The run supervisor after a backend restart: live runs are adopted (not started twice), runs
that ended while it was down are settled with their exit codes, and an interrupted start is
queued again. Real processes, real databases; a fresh ``LocalScheduler`` plays the restarted
backend, which knows nothing but what SQL and the run directories hold."""

import sys
import time
from pathlib import Path

from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.db.models import Event, Run
from backend.scheduler.base import JobSpec, JobState
from backend.scheduler.local import LocalScheduler
from backend.services.supervisor import RunSupervisor
from oni_core.run_layout import LOG_FILE
from tests.support.api import create_run_row

TIMEOUT_S = 30


def _supervisor(client: TestClient) -> RunSupervisor:
    app = client.app
    return RunSupervisor(app.state.session_factory, {"local": LocalScheduler()}, app.state.settings)


def _run(client: TestClient, run_id: int) -> Run:
    with client.app.state.session_factory() as session:
        return session.get(Run, run_id)


def _events(client: TestClient, run_id: int) -> list[str]:
    with client.app.state.session_factory() as session:
        return list(session.scalars(select(Event.kind).where(Event.run_id == run_id)))


def _tick_until_settled(client: TestClient, supervisor: RunSupervisor, run_id: int) -> Run:
    deadline = time.monotonic() + TIMEOUT_S
    while _run(client, run_id).status == "running" and time.monotonic() < deadline:
        time.sleep(0.2)
        supervisor.tick()
    return _run(client, run_id)


def _started_before_restart(client: TestClient, tmp_path: Path, command: str) -> int:
    """A run whose job an earlier backend started (the row says running, with the job's id)."""
    run_dir = tmp_path / "run"
    job_id = LocalScheduler().submit(
        JobSpec(run_id=0, run_dir=run_dir, command=["sh", "-c", command], log_path=run_dir / "log")
    )
    run_id, _headers = create_run_row(
        client, status="running", scheduler_id=job_id, run_dir=str(run_dir)
    )
    return run_id


def test_a_live_run_is_adopted_then_settled(client: TestClient, tmp_path: Path) -> None:
    run_id = _started_before_restart(client, tmp_path, "sleep 2")
    supervisor = _supervisor(client)
    supervisor.tick()
    assert _run(client, run_id).status == "running"
    run = _tick_until_settled(client, supervisor, run_id)
    assert (run.status, run.exit_code) == ("succeeded", 0)
    assert "submitted" not in _events(client, run_id)  # adopted, never started again


def test_a_run_that_ended_while_the_backend_was_down(client: TestClient, tmp_path: Path) -> None:
    run_id = _started_before_restart(client, tmp_path, "exit 4")
    time.sleep(1.0)  # it ends before the "restarted backend" looks
    _supervisor(client).tick()
    run = _run(client, run_id)
    assert (run.status, run.exit_code) == ("failed", 4)
    assert run.finished_at is not None


def test_a_failed_run_says_why_in_the_trainers_words(client: TestClient, tmp_path: Path) -> None:
    """The reason is the trainer's last error line, the exit code after it, not the code alone."""
    run_dir = tmp_path / "run"
    crash = "import sys; print('step 10', flush=True); raise ValueError('no such task: lava')"
    job_id = LocalScheduler().submit(
        JobSpec(run_id=0, run_dir=run_dir, command=[sys.executable, "-c", crash],
                log_path=run_dir / LOG_FILE)
    )  # fmt: skip
    run_id, _headers = create_run_row(
        client, status="running", scheduler_id=job_id, run_dir=str(run_dir)
    )
    run = _tick_until_settled(client, _supervisor(client), run_id)
    assert (run.status, run.exit_code) == ("failed", 1)
    assert run.exit_reason == "ValueError: no such task: lava (exit code 1)"


def test_a_waiting_jobs_reason_is_said_once_per_change(client: TestClient) -> None:
    run_id, _headers = create_run_row(client, status="starting", scheduler="slurm")
    supervisor = _supervisor(client)
    with client.app.state.session_factory() as session:
        run = session.get(Run, run_id)
        for reason in ("Priority", "Priority", "Resources", "Resources"):
            supervisor._apply(session, run, JobState("pending", reason=reason))
        supervisor._apply(session, run, JobState("running"))
        session.commit()
        said = list(session.scalars(
            select(Event.message).where(Event.run_id == run_id, Event.kind == "waiting")
        ))  # fmt: skip
    assert said == ["slurm job pending: Priority", "slurm job pending: Resources"]
    assert _run(client, run_id).status == "running"


def test_an_interrupted_start_is_queued_and_started_once(
    client: TestClient, tmp_path: Path
) -> None:
    # Claimed (starting) by a backend that died before it submitted the job.
    run_id, _headers = create_run_row(
        client, status="starting", run_dir=str(tmp_path / "run"),
        config={"steps": 1000, "preset": "small", "device": "cpu", "eta": 0.5,
                "nu_quantile": 0.5, "label_source": "scripted", "llm_mode": "generate",
                "goal": "default", "threshold": True},
    )  # fmt: skip
    supervisor = _supervisor(client)
    try:
        supervisor.tick()
        run = _run(client, run_id)
        assert run.status == "starting" and run.scheduler_id is not None
        supervisor.tick()
        assert _events(client, run_id).count("submitted") == 1
        assert (tmp_path / "run" / "run-token").stat().st_mode & 0o077 == 0
    finally:
        run = _run(client, run_id)
        if run.scheduler_id:
            supervisor.schedulers["local"].cancel(run.scheduler_id)
