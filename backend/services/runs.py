"""The run lifecycle: queued → starting → running → succeeded | failed | cancelled, with events.

Every status change goes through ``transition``, which refuses moves the lifecycle does not allow
and writes an event in the same transaction.
"""

from collections.abc import Mapping
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import FINAL_STATUSES, Event, PromptVersion, Run, RunGroup, utcnow
from backend.scheduler.base import Scheduler, SchedulerError
from backend.schemas.runs import RunCreate
from backend.services.errors import FieldError
from backend.services.prompts import newest_version
from backend.settings import Settings
from trainer.envs.tasks import TASKS
from trainer.methods import applied_beta

NEXT_STATUSES = {
    "queued": {"starting", "cancelled", "failed"},
    "starting": {"running", "succeeded", "failed", "cancelled", "queued"},
    "running": {"succeeded", "failed", "cancelled", "queued"},  # queued: requeued by Slurm
    # Resumed (POST /runs/{id}/resume): the same run directory, from its last checkpoint.
    "failed": {"queued"},
    "cancelled": {"queued"},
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


class RunRequestError(FieldError):
    """A request the schemas accept but the database, the settings or the lifecycle refuse."""


def prompt_kind_for(method: str) -> str:
    # Ranking (and Motif) learn from preferences between two captions; the rest from one.
    return "pair" if method in ("ranking", "motif") else "label"


def create_runs(session: Session, spec: RunCreate, settings: Settings) -> RunGroup:
    """A group with one queued run per seed (commit is the caller's); the supervisor starts them."""
    if spec.scheduler not in available_schedulers(settings):
        raise RunRequestError(
            "scheduler", f"scheduler {spec.scheduler!r} is not configured on this backend"
        )
    version = _prompt_version(session, spec)
    llm_url = str(spec.llm_url).rstrip("/") if spec.llm_url else settings.llm_url
    if spec.label_source == "llm" and llm_url is None and not _slurm_starts_llm(spec, settings):
        raise RunRequestError(
            "llm_url", "no LLM server: give llm_url, or start the backend with one (ONI_LLM_URL)"
        )
    name = spec.name or f"{'reward_free' if spec.reward_free else spec.task}-{spec.method}"
    config = spec.model_dump(mode="json", exclude={"seeds", "name"})
    # The coefficients the trainer will use, not only those asked for: the run's page and Compare
    # show them, and a later change of the paper's table does not move a queued run.
    ext_coeff = TASKS[spec.task].ext_coeff if spec.ext_coeff is None else spec.ext_coeff
    config["ext_coeff"] = ext_coeff
    config["beta"] = applied_beta(spec.beta, spec.method, spec.task, ext_coeff)
    group = RunGroup(name=name, config={**config, "seeds": spec.seeds})
    session.add(group)
    session.flush()
    for seed in spec.seeds:
        run = Run(
            group_id=group.id,
            name=f"{name}-s{seed}" if len(spec.seeds) > 1 else name,
            task=spec.task,
            method=spec.method,
            seed=seed,
            config=config,
            prompt_version_id=version.id,
            status="queued",
            scheduler=spec.scheduler,
            llm_url=llm_url,
            llm_model=spec.llm_model or settings.llm_model,
            warm_start=spec.warm_start,
        )
        session.add(run)
        session.flush()
        run.run_dir = str((settings.runs_dir / str(run.id)).resolve())
        add_event(session, run, "created", f"queued on {spec.scheduler}", group_id=group.id)
    return group


def _prompt_version(session: Session, spec: RunCreate) -> PromptVersion:
    kind = prompt_kind_for(spec.method)
    if spec.prompt_version_id is not None:
        version = session.get(PromptVersion, spec.prompt_version_id)
        if version is None:
            raise RunRequestError(
                "prompt_version_id", f"prompt version {spec.prompt_version_id} does not exist", 404
            )
        if version.kind != kind:
            raise RunRequestError(
                "prompt_version_id",
                f"method {spec.method} needs a {kind} prompt; version {version.id} is a "
                f"{version.kind} prompt",
            )
        return version
    version = newest_version(session, spec.goal, kind)
    if version is None:
        raise RunRequestError("goal", f"goal {spec.goal!r} has no {kind} prompt", 404)
    return version


def cancel_run(session: Session, run: Run, schedulers: Mapping[str, Scheduler]) -> None:
    """Stop a run wherever it is; a finished run is left as it is (409)."""
    if run.status in FINAL_STATUSES:
        raise RunRequestError("run_id", f"run {run.id} already {run.status}", 409)
    if run.scheduler_id is not None:
        try:
            schedulers[run.scheduler].cancel(run.scheduler_id)
        except SchedulerError as err:
            raise RunRequestError("run_id", f"the scheduler refused: {err}", 502) from err
    transition(session, run, "cancelled", "cancelled by request")


def resume_run(session: Session, run: Run) -> None:
    """Queue a failed or cancelled run again; it continues from its last checkpoint."""
    if run.status not in ("failed", "cancelled"):
        raise RunRequestError("run_id", f"run {run.id} is {run.status}; only a failed or "
                              "cancelled run can be resumed", 409)  # fmt: skip
    previous = {"exit_code": run.exit_code, "exit_reason": run.exit_reason}
    run.scheduler_id = None
    run.exit_code = run.exit_reason = run.finished_at = None
    transition(session, run, "queued", "resumed: continues from its last checkpoint", **previous)


def available_schedulers(settings: Settings) -> set[str]:
    return {"local", "slurm"} if settings.slurm_enabled else {"local"}


def _slurm_starts_llm(spec: RunCreate, settings: Settings) -> bool:
    return spec.scheduler == "slurm" and settings.slurm_llm_model_path is not None


DEMO_STEPS = 200_000  # a few minutes on a laptop: long enough to watch the curves grow


def queue_demo_run(session: Session, settings: Settings) -> RunGroup | None:
    """The first start of `oni serve` shows a live run instead of an empty dashboard."""
    if session.scalar(select(Run.id).limit(1)) is not None:
        return None
    label_source = "llm" if settings.llm_url else "scripted"
    spec = RunCreate(name="demo", steps=DEMO_STEPS, label_source=label_source)
    group = create_runs(session, spec, settings)
    session.commit()
    return group
