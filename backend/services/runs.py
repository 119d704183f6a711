"""The run lifecycle: queued → starting → running → succeeded | failed | cancelled, with events.

Every status change goes through ``transition``, which refuses moves the lifecycle does not allow
and writes an event in the same transaction.
"""

import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlsplit

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session

from backend.db.models import (
    FINAL_STATUSES,
    Caption,
    CaptionStat,
    Event,
    IngestBatch,
    Label,
    Metric,
    MetricRollup,
    PairLabel,
    PromptVersion,
    Run,
    RunGroup,
    Token,
    utcnow,
)
from backend.db.session import rowcount
from backend.scheduler.base import Scheduler, SchedulerError
from backend.schemas.ingest import MetricPoint
from backend.schemas.runs import GroupPatch, RunCreate, RunDeleted, RunPatch
from backend.services.errors import FieldError
from backend.services.llm_check import LLMServerState, check_serves, default_mode
from backend.services.prompts import production_version
from backend.settings import Settings, llm_key
from oni_core.run_layout import TRAINER_OUT, checkpoint_glob
from oni_core.tasks import TASKS
from trainer.methods import FEEDBACK, applied_beta, prompt_kind
from trainer.sf_args import SfArgError, argv_of, validate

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


# The metrics the runs table summarises (last value, its step, best value) from ingest on.
SUMMARY_KEYS = ("reward", "success", "fps")


def note_progress(session: Session, run: Run, points: Sequence[MetricPoint]) -> None:
    """The trainer reported in (an ingest batch): it is alive, has trained to its newest point,
    and its summary takes in the batch's points of the summary keys."""
    if run.status == "starting":
        transition(session, run, "running", "the trainer reported in")
    env_step = max((p.env_step for p in points), default=None)
    if env_step is not None and env_step > run.env_steps:
        run.env_steps = env_step
    summary = {key: dict(value) for key, value in (run.summary or {}).items()}
    for point in points:
        if point.key not in SUMMARY_KEYS:
            continue
        entry = summary.get(point.key)
        if entry is None:
            summary[point.key] = {"last": point.value, "step": point.env_step, "best": point.value}
            continue
        if point.env_step >= entry["step"]:  # a later point at the same step replaces the last
            entry["last"], entry["step"] = point.value, point.env_step
        entry["best"] = max(entry["best"], point.value)
    if summary != run.summary:
        run.summary = summary  # a new object: the JSON column sees a change only on assignment


class RunRequestError(FieldError):
    """A request the schemas accept but the database, the settings or the lifecycle refuse."""


def create_runs(
    session: Session, spec: RunCreate, settings: Settings, llm_engine: str | None = None
) -> RunGroup:
    """A group with one queued run per seed (commit is the caller's); the supervisor starts them.
    ``llm_engine`` is what the launch's LLM server said it is (check_llm_for_launch)."""
    if spec.scheduler not in available_schedulers(settings):
        raise RunRequestError(
            "scheduler", f"scheduler {spec.scheduler!r} is not configured on this backend"
        )
    # A local run's model is on this host; a Slurm run's on the cluster, which it checks itself.
    local_model = spec.motif_model is not None and spec.scheduler == "local"
    if local_model and not Path(str(spec.motif_model)).is_file():
        raise RunRequestError(
            "motif_model", f"no such file on this host: {spec.motif_model} "
            "(write one with `oni motif train`)",
        )  # fmt: skip
    version = _prompt_version(session, spec)
    llm_url, llm_model = llm_endpoint(spec, settings)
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
    # The mode the run's server serves well, unless the launch names one (llm_check says why).
    config["llm_mode"] = (
        spec.llm_mode
        or default_mode(llm_engine or llm_engine_of(spec, llm_url, settings), spec.method)[0]
    )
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
            llm_model=llm_model,
            warm_start=spec.warm_start,
        )
        session.add(run)
        session.flush()
        run.run_dir = str((settings.runs_dir / str(run.id)).resolve())
        add_event(session, run, "created", f"queued on {spec.scheduler}", group_id=group.id)
    return group


def llm_endpoint(spec: RunCreate, settings: Settings) -> tuple[str | None, str]:
    """The LLM server URL and model a launch's runs will use: its own, else the backend's."""
    url = str(spec.llm_url).rstrip("/") if spec.llm_url else settings.llm_url
    return url, spec.llm_model or settings.llm_model


def llm_engine_of(spec: RunCreate, url: str | None, settings: Settings) -> str | None:
    """The server a run will talk to, known without asking it: the vLLM its Slurm job starts, or
    llama.cpp where ``oni serve`` starts its embedded server (which answers only once its model
    has loaded, after the backend started)."""
    if url is None:
        return "vllm" if _slurm_starts_llm(spec, settings) else None
    parts = urlsplit(url)
    local = parts.hostname in ("127.0.0.1", "localhost")
    return "llama.cpp" if local and parts.port == settings.llm_port else None


def check_sf_args(spec: RunCreate) -> None:
    """FieldError naming ``sf_args`` unless Sample Factory's parser takes the launch's flags (the
    first launch with any imports Sample Factory, a few seconds)."""
    if not spec.sf_args:
        return
    try:
        validate(argv_of(spec.sf_args))
    except SfArgError as error:
        raise RunRequestError("sf_args", str(error)) from None


def check_llm_for_launch(spec: RunCreate, settings: Settings) -> LLMServerState | None:
    """Ask the server a launch names whether it serves the launch's model (None: the launch asks
    no LLM, its method none, Motif or ELLM-BoW, or its Slurm job starts its own); FieldError when
    it does not, or when a
    server the launch names itself is down (llm_check says why the backend's own may be)."""
    url, model = llm_endpoint(spec, settings)
    asks_llm = spec.label_source == "llm" and FEEDBACK[spec.method] is not None
    if not asks_llm or url is None or _slurm_starts_llm(spec, settings):
        return None
    own = url == settings.llm_url
    key = llm_key(settings) if own else None  # never sent to a server a launch names
    return check_serves(url, model, settings.llm_probe_timeout_s, refuse_down=not own, api_key=key)


def _prompt_version(session: Session, spec: RunCreate) -> PromptVersion:
    kind = prompt_kind(spec.method)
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
    version = production_version(session, spec.goal, kind)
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
    """Queue a failed or cancelled run again; it continues from its last checkpoint.

    A run that trained but left no checkpoint (stopped before its first save) is refused: its
    trainer would start again from step 0 in the same series, and its curves would mix two
    attempts' steps into one zig-zag under the old maximum. A run that never reported a step has
    nothing to mix and starts from 0."""
    if run.status not in ("failed", "cancelled"):
        raise RunRequestError("run_id", f"run {run.id} is {run.status}; only a failed or "
                              "cancelled run can be resumed", 409)  # fmt: skip
    checkpoint = last_checkpoint_step(run)
    trained = (
        run.env_steps > 0
        or session.scalar(select(Metric.id).where(Metric.run_id == run.id).limit(1)) is not None
    )
    if checkpoint is None and trained:
        every = run.config.get("save_every_sec", "save_every_sec")
        raise RunRequestError(
            "run_id",
            f"run {run.id} has no checkpoint to resume from: it stopped at "
            f"{run.env_steps:,} env steps, before its first checkpoint (one every {every} s). "
            "Resuming would train again from step 0 into the same curves; launch a new run "
            "with the same config instead.",
            409,
        )
    previous = {"exit_code": run.exit_code, "exit_reason": run.exit_reason}
    run.scheduler_id = None
    run.exit_code = run.exit_reason = run.finished_at = None
    if checkpoint is None:
        message = "resumed: starts from step 0 (it had not trained yet)"
    else:
        message = f"resumed: continues from its checkpoint at {checkpoint:,} env steps"
    if checkpoint is not None and checkpoint < run.env_steps:
        # The steps between the checkpoint and the stop are trained again. As W&B does on a
        # resume, the new attempt's points up to the old maximum are dropped at ingest, so each
        # step of the series comes from one attempt (the stopped one's points there are kept).
        run.config = {**run.config, RESUME_FLOOR: run.env_steps}
        message += (
            f"; its new points up to {run.env_steps:,} env steps, where the stopped attempt's "
            "points are kept, are not stored"
        )
    transition(session, run, "queued", message, **previous, checkpoint_step=checkpoint)


# Run config key: ingest drops metric points at or below this env step (see resume_run).
RESUME_FLOOR = "_resume_floor"


def last_checkpoint_step(run: Run) -> int | None:
    """The env steps of the run's newest Sample Factory checkpoint
    (``train/<experiment>/checkpoint_p<policy>/checkpoint_<train step>_<env steps>.pth``), or
    None without one."""
    if run.run_dir is None:
        return None
    steps = []
    for path in Path(run.run_dir, TRAINER_OUT).glob(f"*/{checkpoint_glob()}"):
        tail = path.stem.rsplit("_", 1)[-1]
        if tail.isdigit():
            steps.append(int(tail))
    return max(steps, default=None)


def edit(target: Run | RunGroup, patch: GroupPatch) -> None:
    """Apply the name, tags and note a PATCH gave; a field left out is kept."""
    for field, value in patch.model_dump(exclude_unset=True, exclude={"archived"}).items():
        if value is None:
            raise RunRequestError(field, f"{field} cannot be null; leave it out to keep it")
        setattr(target, field, value)


def edit_run(run: Run, patch: RunPatch) -> None:
    edit(run, patch)
    if "archived" not in patch.model_fields_set:
        return
    if patch.archived is None:
        raise RunRequestError("archived", "archived is true or false")
    if not patch.archived:
        run.archived_at = None
    elif run.archived_at is None:  # archiving twice keeps the first date
        run.archived_at = utcnow()


def delete_run(session: Session, run: Run, settings: Settings, delete_files: bool) -> RunDeleted:
    """Remove a finished run's rows (the commit, then the files, are the caller's: see
    ``delete_run_files``). Its labels stay: they are the caption's, prompt version's and model's,
    reused by later runs; only their run becomes empty. Caption counts lose the run's share."""
    if run.status not in FINAL_STATUSES:
        raise RunRequestError(
            "run_id", f"run {run.id} is {run.status}; cancel it before deleting it", 409
        )
    rows: dict[str, int] = {}
    # Its share of how often each caption was seen, before its caption_stats go.
    share = (
        select(CaptionStat.count)
        .where(CaptionStat.run_id == run.id, CaptionStat.caption_id == Caption.id)
        .scalar_subquery()
    )
    seen_by_run = select(CaptionStat.caption_id).where(CaptionStat.run_id == run.id)
    session.execute(
        update(Caption).where(Caption.id.in_(seen_by_run)).values(seen=Caption.seen - share),
        execution_options={"synchronize_session": False},
    )
    for name, model in (("metrics", Metric), ("metric_rollups", MetricRollup),
                        ("caption_stats", CaptionStat), ("events", Event),
                        ("ingest_batches", IngestBatch), ("tokens", Token)):  # fmt: skip
        result = session.execute(
            delete(model).where(model.run_id == run.id),
            execution_options={"synchronize_session": False},
        )
        rows[name] = rowcount(result)
    kept = 0
    for label_model in (Label, PairLabel):
        result = session.execute(
            update(label_model).where(label_model.run_id == run.id).values(run_id=None),
            execution_options={"synchronize_session": False},
        )
        kept += rowcount(result)
    group_id = run.group_id
    session.delete(run)
    session.flush()
    group_deleted = False
    if group_id is not None:
        left = session.scalar(select(func.count()).where(Run.group_id == group_id))
        if left == 0:
            session.execute(delete(RunGroup).where(RunGroup.id == group_id))
            group_deleted = True
    rows["runs"] = 1
    rows["run_groups"] = int(group_deleted)
    run_dir = Path(run.run_dir).resolve() if run.run_dir else None
    files: Literal["deleted", "kept", "none"]
    if run_dir is None or not run_dir.is_dir():
        files = "none"
    elif delete_files and run_dir.is_relative_to(settings.runs_dir.resolve()):
        files = "deleted"
    else:  # asked to keep them, or a directory outside this backend's runs (never deleted)
        files = "kept"
    return RunDeleted(
        run_id=run.id, rows=rows, labels_kept=kept, group_deleted=group_deleted, files=files,
        run_dir=str(run_dir) if run_dir else None,
    )  # fmt: skip


def delete_run_files(deleted: RunDeleted) -> None:
    """After the rows' commit: a failed delete of files must not bring the rows back."""
    if deleted.files == "deleted" and deleted.run_dir:
        shutil.rmtree(deleted.run_dir)


def available_schedulers(settings: Settings) -> set[str]:
    return {"local", "slurm"} if settings.slurm_enabled else {"local"}


def _slurm_starts_llm(spec: RunCreate, settings: Settings) -> bool:
    return spec.scheduler == "slurm" and settings.slurm_llm_model_path is not None


DEMO_STEPS = 200_000  # a few minutes on a laptop: long enough to watch the curves grow


def queue_demo_run(session: Session, settings: Settings) -> RunGroup | None:
    """The first start of `oni serve` shows a live run instead of an empty dashboard."""
    if session.scalar(select(Run.id).limit(1)) is not None:
        return None
    label_source: Literal["llm", "scripted"] = "llm" if settings.llm_url else "scripted"
    spec = RunCreate(name="demo", steps=DEMO_STEPS, label_source=label_source)
    group = create_runs(session, spec, settings)
    session.commit()
    return group
