"""Goals and prompt versions: the paper's defaults as seed data, versioned edits, and diffs."""

import difflib

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.db.models import PROMPT_KINDS, Goal, PromptPromotion, PromptVersion
from backend.schemas.prompt_diff import PromptDiff
from backend.schemas.prompts import PromptVersionCreate, PromptVersionOut
from backend.services.errors import FieldError
from oni_core.prompts import shipped
from oni_core.templates import validate_template

SEED_GOALS = ("default", "combat", "gold")
SEED_AUTHOR = "seed"


class PromptError(FieldError):
    """Bad prompt input; ``field`` names the request field at fault."""


def seed_defaults(session: Session) -> None:
    """Insert the paper's goals and v1 prompts where missing; never touches existing rows."""
    system_prompt = shipped("system")
    for goal_name in SEED_GOALS:
        goal = session.scalar(select(Goal).where(Goal.name == goal_name))
        if goal is None:
            goal = Goal(name=goal_name, description=shipped(f"goal_{goal_name}").strip())
            session.add(goal)
            session.flush()
        for kind, parser in PROMPT_KINDS.items():
            exists = session.scalar(
                select(PromptVersion.id).where(
                    PromptVersion.goal_id == goal.id, PromptVersion.kind == kind
                )
            )
            if exists is None:
                version = PromptVersion(
                    goal_id=goal.id,
                    kind=kind,
                    version=1,
                    system_prompt=system_prompt,
                    template=shipped(f"{kind}_{goal_name}"),
                    parser=parser,
                    author=SEED_AUTHOR,
                    note="ONI paper, appendix B",
                )
                session.add(version)
                session.flush()
                promote(session, version, SEED_AUTHOR)
    session.commit()


def production_version(session: Session, goal: str, kind: str) -> PromptVersion | None:
    """The goal's promoted prompt of ``kind``: what a launch pins when it names no version."""
    return session.scalar(
        select(PromptVersion)
        .join(PromptPromotion, PromptPromotion.prompt_version_id == PromptVersion.id)
        .join(Goal, Goal.id == PromptPromotion.goal_id)
        .where(Goal.name == goal, PromptPromotion.kind == kind)
        .order_by(PromptPromotion.id.desc())
        .limit(1)
    )


def production_ids(session: Session) -> set[int]:
    """The ids of every goal's and kind's promoted version (for listings)."""
    newest = (
        select(func.max(PromptPromotion.id))
        .group_by(PromptPromotion.goal_id, PromptPromotion.kind)
        .scalar_subquery()
    )
    return set(
        session.scalars(
            select(PromptPromotion.prompt_version_id).where(PromptPromotion.id.in_(newest))
        )
    )


def promote(session: Session, version: PromptVersion, author: str) -> None:
    """Make ``version`` what launches of its goal and kind pin from now on (commit is the
    caller's); promoting an older one is a rollback. Runs already launched keep theirs."""
    session.add(
        PromptPromotion(
            goal_id=version.goal_id, kind=version.kind, prompt_version_id=version.id,
            author=author,
        )
    )  # fmt: skip
    session.flush()


def create_version(session: Session, spec: PromptVersionCreate, author: str) -> PromptVersion:
    """Add a new immutable version (commit is the caller's)."""
    if spec.parent_id is not None:
        parent = session.get(PromptVersion, spec.parent_id)
        if parent is None:
            raise PromptError("parent_id", f"prompt version {spec.parent_id} does not exist", 404)
        goal_id, kind = parent.goal_id, parent.kind
        template = spec.template if spec.template is not None else parent.template
        system_prompt = (
            spec.system_prompt if spec.system_prompt is not None else parent.system_prompt
        )
    else:
        goal = session.scalar(select(Goal).where(Goal.name == spec.goal))
        if goal is None:
            raise PromptError("goal", f"goal {spec.goal!r} does not exist", 404)
        assert spec.kind is not None and spec.template is not None  # checked by the schema
        goal_id, kind, template = goal.id, spec.kind, spec.template
        if _latest_version(session, goal_id, kind) is not None:
            raise PromptError(
                "parent_id",
                f"goal {spec.goal!r} already has {kind} prompts; edit one by giving parent_id",
                409,
            )
        system_prompt = spec.system_prompt if spec.system_prompt is not None else ""

    try:
        validate_template(template, kind)
    except ValueError as err:
        raise PromptError("template", str(err)) from err

    version = PromptVersion(
        goal_id=goal_id,
        kind=kind,
        version=(_latest_version(session, goal_id, kind) or 0) + 1,
        system_prompt=system_prompt,
        template=template,
        parser=PROMPT_KINDS[kind],
        parent_id=spec.parent_id,
        author=author,
        note=spec.note,
    )
    session.add(version)
    session.flush()
    if spec.parent_id is None:
        promote(session, version, author)  # a goal's first prompt of a kind is what it launches
    return version


def _latest_version(session: Session, goal_id: int, kind: str) -> int | None:
    return session.scalar(
        select(func.max(PromptVersion.version)).where(
            PromptVersion.goal_id == goal_id, PromptVersion.kind == kind
        )
    )


def diff_versions(version: PromptVersion, against: PromptVersion) -> PromptDiff:
    """What changed from ``against`` to ``version``, line by line."""

    def diff(old: str, new: str, what: str) -> list[str]:
        return list(
            difflib.unified_diff(
                old.splitlines(),
                new.splitlines(),
                fromfile=f"{what} (version {against.id})",
                tofile=f"{what} (version {version.id})",
                lineterm="",
            )
        )

    return PromptDiff(
        version=PromptVersionOut.model_validate(version),
        against=PromptVersionOut.model_validate(against),
        same_goal=version.goal_id == against.goal_id,
        same_kind=version.kind == against.kind,
        system_prompt_diff=diff(against.system_prompt, version.system_prompt, "system_prompt"),
        template_diff=diff(against.template, version.template, "template"),
    )


def list_versions_of(session: Session, goal: str | None, kind: str | None) -> list[PromptVersion]:
    """Versions of a goal (all goals: None) and kind, newest first within each goal and kind."""
    query = select(PromptVersion).join(Goal)
    if goal is not None:
        query = query.where(Goal.name == goal)
    if kind is not None:
        query = query.where(PromptVersion.kind == kind)
    query = query.order_by(Goal.id, PromptVersion.kind, PromptVersion.version.desc())
    return list(session.scalars(query))
