"""A run trained outside the backend becomes one of its runs: a finished row in a group of one,
its files copied into the backend's runs directory, its prompt text matched to a prompt version
(or added as one), and a run token with which `oni import` ships its records through ingest."""

import shutil
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Goal, PromptVersion, Run, RunGroup, utcnow
from backend.schemas.common import PromptKind
from backend.schemas.imports import PromptText, RunImport
from backend.schemas.prompts import PromptVersionCreate
from backend.services.errors import FieldError
from backend.services.prompts import create_version, production_version
from backend.services.run_files import HIDDEN
from backend.services.runs import add_event
from backend.services.tokens import create_token
from backend.settings import Settings
from oni_core.prompts import prompt_sha256
from oni_core.run_layout import RUN_CONFIG, TRAINER_OUT
from trainer.methods import prompt_kind


def _source(path: str | None) -> Path | None:
    if path is None:
        return None
    source = Path(path)
    if not (source / RUN_CONFIG).is_file():
        raise FieldError("path", f"{path} is not a trained run's directory (no {RUN_CONFIG})")
    return source


def _prompt_version(
    session: Session, goal: str, kind: PromptKind, prompt: PromptText | None
) -> tuple[PromptVersion | None, bool]:
    """The version with the run's prompt text, or a new one; (None, False) without a text."""
    if prompt is None:
        return None, False
    wanted = prompt_sha256(prompt.system_prompt, prompt.template)
    versions = session.scalars(
        select(PromptVersion).join(Goal).where(Goal.name == goal, PromptVersion.kind == kind)
    ).all()
    for version in versions:
        if prompt_sha256(version.system_prompt, version.template) == wanted:
            return version, False
    parent = production_version(session, goal, kind) if versions else None
    spec = PromptVersionCreate(
        parent_id=parent.id if parent else None,
        goal=None if parent else goal,
        kind=None if parent else kind,
        system_prompt=prompt.system_prompt,
        template=prompt.template,
        note="the text of an imported run's labels",
    )  # fmt: skip
    try:
        return create_version(session, spec, author="oni import"), True
    except FieldError as error:  # the goal does not exist, or the text is no valid template
        raise FieldError(f"prompt.{error.field}", str(error), error.status) from error


def import_run(session: Session, spec: RunImport, settings: Settings) -> tuple[Run, str, bool]:
    """The new run (its files copied), its token's secret and whether a prompt version was
    added; commit is the caller's, and nothing is left behind when this raises."""
    if len(spec.run.seeds) != 1:
        raise FieldError("run.seeds", "an imported run has one seed")
    source = _source(spec.path)
    kind = prompt_kind(spec.run.method)
    version, created = _prompt_version(session, spec.run.goal, kind, spec.prompt)
    name = spec.run.name or f"{spec.run.task}-{spec.run.method}"
    config = spec.run.model_dump(mode="json", exclude={"seeds", "name"})
    group = RunGroup(name=name, config={**config, "seeds": spec.run.seeds})
    session.add(group)
    session.flush()
    run = Run(
        group_id=group.id, name=name, task=spec.run.task, method=spec.run.method,
        seed=spec.run.seeds[0], config=config,
        prompt_version_id=version.id if version else None, status=spec.status,
        scheduler="local", finished_at=utcnow(), exit_code=spec.exit_code,
        llm_url=str(spec.run.llm_url) if spec.run.llm_url else None,
        llm_model=spec.run.llm_model,
    )  # fmt: skip
    session.add(run)
    session.flush()
    run_dir = (settings.runs_dir / str(run.id)).resolve()
    run.run_dir = str(run_dir)
    if source is not None:
        if run_dir.exists():  # a directory left by a deleted database's run of the same id
            raise FieldError("path", f"the backend's run directory {run_dir} exists already", 409)
        try:
            shutil.copytree(source, run_dir / TRAINER_OUT, ignore=shutil.ignore_patterns(*HIDDEN))
        except OSError as error:
            shutil.rmtree(run_dir, ignore_errors=True)
            raise FieldError("path", f"could not copy {spec.path}: {error}") from error
    add_event(
        session, run, "imported",
        f"imported from {spec.path}" if spec.path else "imported (records only, no files)",
        group_id=group.id,
    )  # fmt: skip
    _, token = create_token(session, f"import-{run.id}", "run", run.id)
    return run, token, created
