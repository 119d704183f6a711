"""The local scheduler on real processes: exit codes, cancel of a whole process group, and a
second scheduler instance (a restarted backend) finding a live job and its exit code."""

import os
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from backend.scheduler.base import JobSpec, JobState
from backend.scheduler.local import LocalScheduler

TIMEOUT_S = 20


def _job(tmp_path: Path, *command: str) -> JobSpec:
    return JobSpec(run_id=1, run_dir=tmp_path, command=list(command), log_path=tmp_path / "log")


def _wait(predicate: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def _final(scheduler: LocalScheduler, job_id: str, run_dir: Path) -> JobState:
    states: list[JobState] = []
    _wait(lambda: states.append(scheduler.state(job_id, run_dir)) or states[-1].status != "running",
          "the job to end")  # fmt: skip
    return states[-1]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").read_text().split(")")[1].split()[0] != "Z"


def test_exit_codes_and_log(tmp_path: Path) -> None:
    scheduler = LocalScheduler()
    ok = scheduler.submit(_job(tmp_path / "ok", "sh", "-c", "echo hello from the job"))
    assert _final(scheduler, ok, tmp_path / "ok") == JobState("succeeded", exit_code=0)
    assert "hello from the job" in (tmp_path / "ok" / "log").read_text()

    failing = scheduler.submit(_job(tmp_path / "bad", "sh", "-c", "exit 3"))
    state = _final(scheduler, failing, tmp_path / "bad")
    assert (state.status, state.exit_code) == ("failed", 3)


def test_missing_command_fails_the_job(tmp_path: Path) -> None:
    scheduler = LocalScheduler()
    job_id = scheduler.submit(_job(tmp_path, "/nonexistent/oni-trainer"))
    state = _final(scheduler, job_id, tmp_path)
    assert state.status == "failed" and state.exit_code == 127


def test_cancel_kills_the_whole_group(tmp_path: Path) -> None:
    scheduler = LocalScheduler(grace_s=1.0)
    # The grandchild ignores SIGTERM, as a stuck Sample Factory worker might: SIGKILL follows.
    job_id = scheduler.submit(
        _job(tmp_path, "sh", "-c", "sh -c 'trap \"\" TERM; echo $$ > child.pid; sleep 60' & wait")
    )
    _wait(lambda: (tmp_path / "child.pid").exists() and (tmp_path / "child.pid").read_text(),
          "the grandchild")  # fmt: skip
    grandchild = int((tmp_path / "child.pid").read_text())
    scheduler.cancel(job_id)
    _wait(lambda: not _alive(grandchild), "SIGKILL of the grandchild after the grace period")
    assert scheduler.state(job_id, tmp_path).status != "running"
    scheduler.cancel(job_id)  # idempotent


def test_a_restarted_backend_finds_the_live_job_and_its_exit_code(tmp_path: Path) -> None:
    first = LocalScheduler()
    job_id = first.submit(_job(tmp_path, "sh", "-c", "sleep 1; exit 5"))

    second = LocalScheduler()  # knows nothing but the run directory
    assert second.find(1, tmp_path) == job_id
    assert second.state(job_id, tmp_path).status == "running"
    _wait(lambda: first.state(job_id, tmp_path).status != "running", "the job to end")
    state = second.state(job_id, tmp_path)
    assert (state.status, state.exit_code) == ("failed", 5)
    assert second.find(1, tmp_path) is None
