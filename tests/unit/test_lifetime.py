"""Workers die with the trainer, even one the trainer outlived only by moments."""

import contextlib
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

HELPER = """
import os
import time

def worker(parent_pid: int) -> None:
    # As a Sample Factory worker busy importing when its trainer is killed: it reaches
    # die_with_parent_if_worker only after the parent has gone.
    while os.getppid() == parent_pid:
        time.sleep(0.02)
    from trainer.lifetime import die_with_parent_if_worker
    die_with_parent_if_worker()
    time.sleep(120)
"""

PARENT = """
import multiprocessing, os, pathlib, sys
import orphan_helper
child = multiprocessing.get_context("spawn").Process(
    target=orphan_helper.worker, args=(os.getpid(),)
)
child.start()
pathlib.Path(sys.argv[1]).write_text(str(child.pid))
os._exit(0)  # killed, in effect: nothing joins or stops the child
"""


def _gone(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


@pytest.mark.skipif(sys.platform != "linux", reason="the parent-death signal is Linux's")
def test_a_worker_whose_trainer_died_before_it_asked_exits(tmp_path: Path) -> None:
    (tmp_path / "orphan_helper.py").write_text(textwrap.dedent(HELPER))
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(tmp_path), str(Path(__file__).parents[2])]),
    }
    pid_file = tmp_path / "worker.pid"
    subprocess.run(
        [sys.executable, "-c", PARENT, str(pid_file)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60, check=True,
    )  # fmt: skip
    pid = int(pid_file.read_text())
    try:
        deadline = time.monotonic() + 30
        while not _gone(pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _gone(pid), "the orphaned worker is still running"
    finally:
        with contextlib.suppress(psutil.NoSuchProcess):
            psutil.Process(pid).kill()
