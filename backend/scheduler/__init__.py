"""Where runs execute: a local process per run, or a Slurm job (``base.Scheduler``)."""

from backend.scheduler.base import Scheduler
from backend.scheduler.local import LocalScheduler
from backend.settings import Settings


def make_schedulers(settings: Settings) -> dict[str, Scheduler]:
    schedulers: dict[str, Scheduler] = {"local": LocalScheduler(grace_s=settings.cancel_grace_s)}
    return schedulers
