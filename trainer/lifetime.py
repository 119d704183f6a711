"""Child processes that die with their parent.

Sample Factory's workers and the LLM server are children of the trainer (or backend). When the
parent is killed outright (SIGKILL, OOM) nothing runs to stop them, and NetHack rollout workers
then spin forever on the CPU. Linux's parent-death signal has the kernel stop them instead.
"""

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys

_PR_SET_PDEATHSIG = 1


def die_with_parent(sig: signal.Signals = signal.SIGKILL) -> None:
    """Ask the kernel to send ``sig`` to this process when its parent exits (Linux only)."""
    if sys.platform != "linux":
        return
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, sig)


def die_with_parent_if_worker() -> None:
    """``die_with_parent`` in a multiprocessing child; nothing in a top-level process, whose
    parent is a shell that may legitimately exit first (``nohup``).

    The kernel only signals a death that happens after the request: a worker reaches this call
    seconds after it was spawned (imports, model or env construction; many seconds on a loaded
    machine), and a trainer killed in that window would leave it running for good. So a worker
    whose parent has already gone exits here."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return
    die_with_parent()
    if sys.platform == "linux" and os.getppid() != parent.pid:
        os._exit(1)  # reparented: the trainer died before the request was made
