"""Human label overrides: a correction of one (caption, prompt version) with its author and note.

An override is a new row and never touches ``labels``: the LLM's answer stays visible beside it,
and the newest override wins (the trainers poll them by id, see the reporter's endpoint).
"""

from collections.abc import Sequence

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Caption, LabelOverride, PromptVersion
from backend.schemas.captions import OverrideIn, OverrideQuery
from backend.services.errors import FieldError


def create_override(session: Session, spec: OverrideIn, author: str) -> LabelOverride:
    """Add an override (commit is the caller's); FieldError names the body field at fault."""
    if session.get(Caption, spec.caption_id) is None:
        raise FieldError("caption_id", f"caption {spec.caption_id} does not exist", 404)
    version = session.get(PromptVersion, spec.prompt_version_id)
    if version is None:
        raise FieldError(
            "prompt_version_id", f"prompt version {spec.prompt_version_id} does not exist", 404
        )
    if version.kind != "label":
        raise FieldError(
            "prompt_version_id",
            f"prompt version {version.id} is a {version.kind} prompt; overrides correct labels",
            422,
        )
    override = LabelOverride(
        caption_id=spec.caption_id,
        prompt_version_id=spec.prompt_version_id,
        value=spec.value,
        author=author,
        note=spec.note,
    )
    session.add(override)
    session.flush()
    return override


def list_overrides(session: Session, query: OverrideQuery) -> Sequence[LabelOverride]:
    stmt = select(LabelOverride)
    if query.caption_id is not None:
        stmt = stmt.where(LabelOverride.caption_id == query.caption_id)
    if query.prompt_version_id is not None:
        stmt = stmt.where(LabelOverride.prompt_version_id == query.prompt_version_id)
    # Ids grow with time, unlike created_at they never tie.
    return session.scalars(stmt.order_by(LabelOverride.id.desc()).limit(query.limit)).all()
