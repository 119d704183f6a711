"""The run lifecycle: queued → starting → running → succeeded | failed | cancelled, with events.

Every status change goes through ``transition``, which refuses moves the lifecycle does not allow
and writes an event in the same transaction.
"""

from typing import Any

from sqlalchemy.orm import Session

from backend.db.models import FINAL_STATUSES, Event, Run, utcnow

NEXT_STATUSES = {
    "queued": {"starting", "cancelled", "failed"},
    "starting": {"running", "succeeded", "failed", "cancelled", "queued"},
    "running": {"succeeded", "failed", "cancelled", "queued"},  # queued: requeued by Slurm
}


class TransitionError(ValueError):
    pass


def add_event(
    session: Session, run: Run | None, kind: str, message: str = "", **payload: Any
) -> Event:
    event = Event(run_id=run.id if run else None, kind=kind, message=message, payload=payload)
    session.add(event)
    return event


def transition(session: Session, run: Run, status: str, message: str = "", **payload: Any) -> None:
    if status == run.status:
        return
    if status not in NEXT_STATUSES.get(run.status, set()):
        raise TransitionError(f"run {run.id} cannot go from {run.status} to {status}")
    previous, run.status = run.status, status
    now = utcnow()
    if status == "running" and run.started_at is None:
        run.started_at = now
    if status in FINAL_STATUSES:
        run.finished_at = now
    add_event(session, run, "status", message or f"{previous} → {status}", **payload,
              previous=previous, status=status)  # fmt: skip


def note_progress(session: Session, run: Run, env_step: int | None) -> None:
    """The trainer reported in (an ingest batch): it is alive and has trained ``env_step`` steps."""
    if run.status == "starting":
        transition(session, run, "running", "the trainer reported in")
    if env_step is not None and env_step > run.env_steps:
        run.env_steps = env_step
