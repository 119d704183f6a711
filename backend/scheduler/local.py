"""Runs as local processes: one process group per run, its output in a log file.

The scheduler id is ``<pid>:<start time>`` (the start time from /proc tells a live run from an
unrelated process that reuses the pid after a reboot or a long time). The command runs under a
small shell wrapper that writes its exit code to ``<run_dir>/exit_code``: a backend restarted while
the run was alive cannot ``wait()`` for a process it did not start, but it can read that file.
"""

import contextlib
import os
import shlex
import signal
import subprocess
import threading
import time
from pathlib import Path

from backend.scheduler.base import JobSpec, JobState, SchedulerError
from oni_core.run_layout import EXIT_CODE_FILE, PID_FILE

# `exec` is not possible (the exit code must be written after), so sh waits for the command.
WRAPPER = (
    'code=0; "$@" || code=$?; echo "$code" > {exit_file}.tmp && mv {exit_file}.tmp {exit_file}'
)


def _start_time(pid: int) -> str | None:
    """The process's start time (clock ticks since boot), None when it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # Fields after the command name (which may contain spaces): state is field 3, starttime 22.
    fields = stat.rsplit(")", 1)[1].split()
    if fields[0] == "Z":  # exited, not yet reaped by a parent that is not us: it is over
        return None
    return fields[19]


class LocalScheduler:
    name = "local"

    def __init__(self, grace_s: float = 10.0) -> None:
        self.grace_s = grace_s
        self._children: dict[int, subprocess.Popen[bytes]] = {}
        self._lock = threading.Lock()

    def script(self, job: JobSpec) -> str | None:
        return None

    def submit(self, job: JobSpec) -> str:
        job.run_dir.mkdir(parents=True, exist_ok=True)
        (job.run_dir / EXIT_CODE_FILE).unlink(missing_ok=True)
        exit_file = shlex.quote(str(job.run_dir / EXIT_CODE_FILE))
        try:
            with job.log_path.open("ab") as log:
                process = subprocess.Popen(
                    ["sh", "-c", WRAPPER.format(exit_file=exit_file), "oni-run", *job.command],
                    cwd=job.run_dir,
                    env={**os.environ, **job.env},
                    stdin=subprocess.DEVNULL,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,  # its own process group: cancel reaches every worker
                )
        except OSError as err:
            raise SchedulerError(f"cannot start {job.command[0]}: {err}") from err
        with self._lock:
            self._children[process.pid] = process
        start = _start_time(process.pid) or "0"
        scheduler_id = f"{process.pid}:{start}"
        (job.run_dir / PID_FILE).write_text(scheduler_id)
        return scheduler_id

    def state(self, scheduler_id: str, run_dir: Path) -> JobState:
        pid, start = _parse(scheduler_id)
        with self._lock:
            child = self._children.get(pid)
        if child is not None:
            code = child.poll()  # reaps our own child, so it never lingers as a zombie
            if code is None:
                return JobState("running")
            with self._lock:
                self._children.pop(pid, None)
        elif _start_time(pid) == start:
            return JobState("running")
        return _exit_state(run_dir)

    def cancel(self, scheduler_id: str) -> None:
        pid, start = _parse(scheduler_id)
        if _start_time(pid) != start:
            return
        _signal_group(pid, signal.SIGTERM)
        # Not waited for here: the request returns at once; SIGKILL follows after the grace.
        threading.Thread(
            target=self._kill_later, args=(pid,), name=f"kill-{pid}", daemon=True
        ).start()

    def _kill_later(self, pid: int) -> None:
        deadline = time.monotonic() + self.grace_s
        # The whole group, not only its leader: the wrapper shell dies at once on SIGTERM while
        # the trainer and its workers may take longer (or ignore it).
        while time.monotonic() < deadline:
            self._reap(pid)
            if not _group_alive(pid):
                return
            time.sleep(0.1)
        _signal_group(pid, signal.SIGKILL)
        self._reap(pid)

    def _reap(self, pid: int) -> None:
        with self._lock:
            child = self._children.get(pid)
        if child is not None and child.poll() is not None:
            with self._lock:
                self._children.pop(pid, None)

    def find(self, run_id: int, run_dir: Path) -> str | None:
        """The run's process if it is still alive (its id is in ``run_dir``'s pid file)."""
        try:
            scheduler_id = (run_dir / PID_FILE).read_text().strip()
            pid, start = _parse(scheduler_id)
        except (OSError, SchedulerError):
            return None
        return scheduler_id if _start_time(pid) == start else None


def _parse(scheduler_id: str) -> tuple[int, str]:
    pid, _, start = scheduler_id.partition(":")
    try:
        return int(pid), start
    except ValueError:
        raise SchedulerError(f"not a local scheduler id: {scheduler_id!r}") from None


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _signal_group(pid: int, signum: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pid, signum)


def _exit_state(run_dir: Path) -> JobState:
    try:
        code = int((run_dir / EXIT_CODE_FILE).read_text().strip())
    except (OSError, ValueError):
        return JobState("failed", reason="the run's process group ended without an exit code")
    if code == 0:
        return JobState("succeeded", exit_code=0)
    if code in (128 + signal.SIGTERM, -signal.SIGTERM):
        return JobState("cancelled", exit_code=code, reason="terminated")
    return JobState("failed", exit_code=code, reason=f"exit code {code}")
