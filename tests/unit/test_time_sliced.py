"""bench/time_sliced.py: processes share the machine by turns, and nothing outlives the bench."""

import json
import os
import sys
import time
from pathlib import Path

import pytest

from bench.time_sliced import TimeSliced

# Stamps the wall clock every 5 ms for ``seconds`` of its own running, then exits; a child of
# its own (same process group) sleeps on, and its pid is written first.
STAMPER = """
import json, subprocess, sys, time
out, seconds = sys.argv[1], float(sys.argv[2])
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
stamps, ran, last = [], 0.0, time.time()
with open(out + ".child", "w") as f:
    f.write(str(child.pid))
while ran < seconds:
    time.sleep(0.005)
    now = time.time()
    step = now - last
    ran += step if step < 0.05 else 0.0  # a gap is a turn of another process
    last = now
    stamps.append(now)
json.dump(stamps, open(out, "w"))
"""


def _gone(pid: int, within_s: float = 5.0) -> bool:
    """Whether ``pid`` has died (a zombie counts: a SIGKILL is delivered asynchronously)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            with open(f"/proc/{pid}/stat") as f:
                if f.read().split(")")[-1].split()[0] == "Z":
                    return True
        except FileNotFoundError:
            return True
        time.sleep(0.02)
    return False


def _stamper(path: Path, seconds: float) -> list[str]:
    return [sys.executable, "-c", STAMPER, str(path), str(seconds)]


@pytest.mark.timeout(60)
def test_each_process_runs_only_in_its_turns_and_its_group_is_gone_after(tmp_path: Path) -> None:
    commands = {name: _stamper(tmp_path / name, 1.0) for name in ("a", "b")}
    sliced = TimeSliced(commands, tmp_path / "logs", dict(os.environ), slice_s=0.2)
    runs = sliced.run()

    assert {run.returncode for run in runs.values()} == {0}
    for name, run in runs.items():
        stamps = json.loads((tmp_path / name).read_text())
        # Every stamp falls in one of its own turns (a stamp is taken up to a sleep after it).
        late = [t for t in stamps if not any(s <= t <= e + 0.03 for s, e in run.intervals)]
        assert not late, f"{name} ran outside its turns"
        assert len(run.intervals) >= 3  # a second of its own running took several turns
        own = sliced.running_s(name, time.time())
        assert 1.0 <= own < 2.0  # its own running, not the wall time of both
        assert run.cpu_s > 0
        assert _gone(int((tmp_path / f"{name}.child").read_text()))
    a, b = runs["a"].intervals, runs["b"].intervals
    assert all(ea <= sb + 0.01 or eb <= sa + 0.01 for sa, ea in a for sb, eb in b)  # by turns


@pytest.mark.timeout(60)
def test_a_run_past_its_timeout_is_killed_and_reported_failed(tmp_path: Path) -> None:
    sliced = TimeSliced(
        {"slow": _stamper(tmp_path / "slow", 30.0)}, tmp_path / "logs", dict(os.environ),
        slice_s=0.2, timeout_s=0.5,
    )  # fmt: skip
    runs = sliced.run()
    assert runs["slow"].returncode == -9
    assert sliced.running_s("slow", time.time()) < 2.0
    deadline = time.monotonic() + 5
    child = tmp_path / "slow.child"
    while not child.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _gone(int(child.read_text()))
