"""How the reward-model feedback thread shares the CPU with the agent.

On a machine whose cores the rollout workers keep busy, every cycle the reward model trains on is
taken from them. At nice 19 ("low") it gets about 1.5% of a contended core and all of an idle
one; in the kernel's idle class ("idle") only the cycles nobody else wants, which can be none.

"idle", the default, costs the agent nothing; the floor thread of pace.py, at normal priority,
keeps the reward model training where idle cycles are none. "paper" keeps the paper's schedule
where the paper has one: before the 25k rule's switch, the updates that follow each label arrival
run at normal priority, as the authors ran them in the learner process itself; the continuous
phase after it, which ONI Lab moves off the learner's path, runs at nice 19. docs/benchmarks.md
compares them.
"""

import os
import threading

PRIORITIES = ("paper", "idle", "low", "normal")


def phase_priority(priority: str, continuous: bool) -> str:
    """The scheduling the feedback thread takes in a phase of the 25k rule."""
    if priority == "paper":
        return "low" if continuous else "normal"
    return priority


def check_priority(priority: str) -> str:
    if priority not in PRIORITIES:
        raise ValueError(f"priority must be one of {PRIORITIES}, not {priority!r}")
    return priority


def lower_this_threads_priority(priority: str) -> None:
    """Scheduling of the calling thread (Linux schedules threads, not processes): "idle" is
    SCHED_IDLE, run only when no other task wants the core; "low" is nice 19, a small but
    guaranteed share; "normal" leaves it (a thread cannot raise its priority again without
    privileges, hence phase_priority only ever lowers it). Elsewhere nothing changes."""
    if priority == "paper":
        raise ValueError("'paper' is a schedule of phases: lower to phase_priority(...)")
    check_priority(priority)
    tid = threading.get_native_id()
    try:
        if priority == "idle":
            os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
        elif priority == "low":
            os.setpriority(os.PRIO_PROCESS, tid, 19)
    except (AttributeError, OSError):  # not Linux: the thread keeps its priority
        pass
