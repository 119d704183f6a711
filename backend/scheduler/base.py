"""The scheduler interface: what the run supervisor needs from a place that runs trainers.

A scheduler knows jobs, not runs: it starts a command, reports the job's state and stops it. The
run lifecycle (statuses, events, retries) lives in ``backend/services/runs.py``. Every job is
named ``job_name(run_id)`` so that a backend that died between submitting a job and saving its
id can find the job again instead of submitting it twice.
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Protocol

JobStatus = Literal["pending", "running", "succeeded", "failed", "cancelled", "unknown"]


def job_name(run_id: int) -> str:
    return f"oni-run-{run_id}"


@dataclass(frozen=True)
class LLMServerSpec:
    """An LLM server started for the run, beside the trainer (a Slurm heterogeneous job)."""

    command: list[str]  # e.g. ["vllm", "serve", "/models/Llama-3.1-8B-Instruct", "--port", "8000"]
    port: int
    gpus: int = 1


@dataclass(frozen=True)
class JobSpec:
    run_id: int
    run_dir: Path
    # The trainer command; with ``llm_server`` the scheduler appends ``--llm-url`` pointing at it.
    command: list[str]
    log_path: Path
    # Never secrets: the run token travels in a file under run_dir (mode 0600), because
    # environments and scripts end up in logs, `ps`, SQL (the stored Slurm script) and dashboards.
    env: dict[str, str] = field(default_factory=dict)
    llm_server: LLMServerSpec | None = None

    @property
    def name(self) -> str:
        return job_name(self.run_id)


@dataclass(frozen=True)
class JobState:
    status: JobStatus
    exit_code: int | None = None
    reason: str | None = None
    restarts: int = 0  # times the job was requeued (Slurm preemption); 0 locally


class SchedulerError(RuntimeError):
    """The scheduler refused or failed an operation; the message says what it answered."""


class Scheduler(Protocol):
    name: str  # "local" | "slurm", as stored in runs.scheduler

    def script(self, job: JobSpec) -> str | None:
        """The batch script ``submit`` would use (stored with the run), None if there is none."""
        ...

    def submit(self, job: JobSpec) -> str:
        """Start the job; returns its scheduler id. Raises SchedulerError."""
        ...

    def state(self, scheduler_id: str, run_dir: Path) -> JobState:
        """``run_dir`` is the job's: the local scheduler reads a finished job's exit code there."""
        ...

    def cancel(self, scheduler_id: str) -> None:
        """Stop the job (idempotent: cancelling a finished job does nothing)."""
        ...

    def find(self, run_id: int, run_dir: Path) -> str | None:
        """The id of a live job submitted for ``run_id`` (by name), if any."""
        ...
