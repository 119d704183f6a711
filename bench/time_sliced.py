"""Processes that share the machine by turns, so that a noisy host slows them alike.

On a shared VM the same work runs at a speed that wanders by ±15% from one minute to the next
(docs/benchmarks.md), so runs made one after another differ by more than the few percent a
benchmark is after. Here every process of a comparison is started at once, each in a session of
its own, and all but one are stopped (SIGSTOP to the whole process group) at any moment: each in
turn runs alone for ``slice_s`` on the whole machine, then waits while the others run theirs.
Over a run the host's slow and fast seconds are dealt out to all of them, and each process still
sees what it would alone: every core, and idle cycles whenever its own threads leave some (a
process sharing the machine concurrently would take those).

``running_s(name, t)`` converts a wall-clock time (``time.time()``) into the seconds that process
had run by then, which is what rates must be divided by. A descendant that starts a session of
its own leaves the group and would run through the others' turns: the trainers the throughput
bench starts (scripted labels, no LLM server) keep theirs.
"""

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Sliced:
    name: str
    process: subprocess.Popen[bytes]
    log: Path
    intervals: list[tuple[float, float]] = field(default_factory=list)  # (start, end), running
    returncode: int | None = None
    cpu_s: float = 0.0  # user + system of the process and every descendant it reaped

    def signal(self, sig: signal.Signals) -> None:
        with contextlib.suppress(ProcessLookupError):  # the whole group has exited
            os.killpg(self.process.pid, sig)


class TimeSliced:
    """Runs ``commands`` (name -> argv) by turns of ``slice_s`` until every one has exited or
    ``timeout_s`` of its own running time has passed (then it is killed and counted failed).
    Each command's stdout and stderr go to ``logs/<name>.log``."""

    def __init__(
        self,
        commands: dict[str, Sequence[str]],
        logs: Path,
        env: dict[str, str],
        slice_s: float = 1.0,
        timeout_s: float = 1800.0,
    ) -> None:
        self.slice_s = slice_s
        self.timeout_s = timeout_s
        self.runs: dict[str, Sliced] = {}
        logs.mkdir(parents=True, exist_ok=True)
        try:
            for name, argv in commands.items():
                log = logs / f"{name}.log"
                with log.open("wb") as out:
                    process = subprocess.Popen(
                        argv, env=env, stdout=out, stderr=subprocess.STDOUT,
                        start_new_session=True,
                    )  # fmt: skip
                run = Sliced(name, process, log)
                run.signal(signal.SIGSTOP)  # the first turn starts it again
                self.runs[name] = run
        except BaseException:
            self.kill()
            raise

    def run(self) -> dict[str, Sliced]:
        """Deal out the turns; returns every command's record (``returncode`` set)."""
        try:
            live = list(self.runs.values())
            while live:
                for run in list(live):
                    start = time.time()
                    run.signal(signal.SIGCONT)
                    exited = self._run_turn(run)
                    end = time.time()
                    run.intervals.append((start, end))
                    if exited:
                        live.remove(run)
                    elif self.running_s(run.name, end) > self.timeout_s:
                        self._kill(run)
                        live.remove(run)
                    else:
                        run.signal(signal.SIGSTOP)
            return self.runs
        finally:
            self.kill()

    def _run_turn(self, run: Sliced) -> bool:
        """Let ``run`` go for one slice, or until it exits (reaped here, with its CPU time)."""
        deadline = time.monotonic() + self.slice_s
        while True:
            pid, status, usage = os.wait4(run.process.pid, os.WNOHANG)
            if pid:
                run.returncode = os.waitstatus_to_exitcode(status)
                run.cpu_s = usage.ru_utime + usage.ru_stime
                run.process.returncode = run.returncode  # Popen must not wait for it again
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(left, 0.02))

    def running_s(self, name: str, at: float) -> float:
        """Seconds ``name`` had run by wall-clock time ``at``."""
        return sum(max(0.0, min(end, at) - start) for start, end in self.runs[name].intervals)

    def _kill(self, run: Sliced) -> None:
        # The whole group, even after its leader exited: nothing a run started outlives it. A
        # stopped process dies of SIGKILL without being continued.
        run.signal(signal.SIGKILL)
        if run.returncode is None:
            _, status, usage = os.wait4(run.process.pid, 0)
            run.returncode = os.waitstatus_to_exitcode(status)
            run.cpu_s = usage.ru_utime + usage.ru_stime
            run.process.returncode = run.returncode

    def kill(self) -> None:
        """Kill whatever still runs (an error, Ctrl-C, or a timeout)."""
        for run in self.runs.values():
            self._kill(run)
