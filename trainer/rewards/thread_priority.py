"""How the reward-model feedback thread shares the CPU with the agent.

On a machine whose cores the rollout workers keep busy, every cycle the reward model trains on is
taken from them. At nice 19 ("low", the default) it gets about 1.5% of a contended core and all of
an idle one; in the kernel's idle class ("idle") only the cycles nobody else wants, which can be
none. docs/benchmarks.md compares the three.
"""

import os
import threading

PRIORITIES = ("idle", "low", "normal")


def check_priority(priority: str) -> str:
    if priority not in PRIORITIES:
        raise ValueError(f"priority must be one of {PRIORITIES}, not {priority!r}")
    return priority


def lower_this_threads_priority(priority: str) -> None:
    """Scheduling of the calling thread (Linux schedules threads, not processes): "idle" is
    SCHED_IDLE, run only when no other task wants the core; "low" is nice 19, a small but
    guaranteed share; "normal" leaves it. Elsewhere "idle" and "low" fall back to nothing."""
    check_priority(priority)
    tid = threading.get_native_id()
    try:
        if priority == "idle":
            os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
        elif priority == "low":
            os.setpriority(os.PRIO_PROCESS, tid, 19)
    except (AttributeError, OSError):  # not Linux: the thread keeps its priority
        pass
