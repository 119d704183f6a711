"""Where runs execute: a local process per run, or a Slurm job (``base.Scheduler``)."""

from backend.scheduler.base import Scheduler
from backend.scheduler.local import LocalScheduler
from backend.scheduler.slurm import SlurmConfig, SlurmScheduler
from backend.settings import Settings


def make_schedulers(settings: Settings) -> dict[str, Scheduler]:
    schedulers: dict[str, Scheduler] = {"local": LocalScheduler(grace_s=settings.cancel_grace_s)}
    if settings.slurm_enabled:
        schedulers["slurm"] = SlurmScheduler(
            SlurmConfig(
                partition=settings.slurm_partition,
                time_limit=settings.slurm_time_limit,
                trainer_cpus=settings.slurm_trainer_cpus,
                trainer_gpus=settings.slurm_trainer_gpus,
                llm_cpus=settings.slurm_llm_cpus,
                extra_args=tuple(settings.slurm_extra_args),
                bin_dir=settings.slurm_bin_dir,
                command_timeout_s=settings.slurm_command_timeout_s,
            )
        )
    return schedulers
