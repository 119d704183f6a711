"""The labels a trainer reads back from SQL: its own when it starts again, earlier runs' for a
warm start, and human overrides while it runs; apart from ingest, which only writes.

Own labels are a reliability rule. A resumed trainer takes its earlier answers from its run dir's
``labels.jsonl``; SQL holds every one the backend acknowledged, so it also brings them back when
that file is gone or behind (a Slurm requeue on another node, a run dir restored from a backup).
Only ``ok`` labels: a parse failure carries no value to put in the hash table.
"""

from collections.abc import Iterator
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.db.models import Caption, Label, LabelOverride, Run

FETCH_ROWS = 5_000  # rows per round trip of the streamed query
_WARM_START_FETCH = 2_000


def own_labels(session: Session, run: Run) -> Iterator[tuple[str, float]]:
    """(caption, value) of every ok label the run itself stored; streamed, never all in memory."""
    query = (
        select(Caption.text, Label.value)
        .join(Caption, Caption.id == Label.caption_id)
        .where(
            Label.run_id == run.id,
            Label.parse_status == "ok",
            Label.value.is_not(None),
        )
        .order_by(Label.id)
        .execution_options(yield_per=FETCH_ROWS)
    )
    for text, value in session.execute(query):
        assert value is not None  # the query leaves NULL values out
        yield text, value


def overrides_after(session: Session, run: Run, after: int, limit: int) -> list[dict[str, Any]]:
    """Overrides of the run's prompt version with id > ``after``, oldest first.

    A run without warm start gets only the overrides made since it was created: like the LLM
    labels of earlier runs, earlier human labels would change what the paper's setup measures.
    """
    if run.prompt_version_id is None:
        return []
    query = (
        select(LabelOverride.id, Caption.text, LabelOverride.value)
        .join(Caption, Caption.id == LabelOverride.caption_id)
        .where(LabelOverride.prompt_version_id == run.prompt_version_id, LabelOverride.id > after)
        .order_by(LabelOverride.id)
        .limit(limit)
    )
    if not run.warm_start:
        query = query.where(LabelOverride.created_at >= run.created_at)
    return [{"id": i, "caption": text, "value": value} for i, text, value in session.execute(query)]


def warm_start_labels(session: Session, run: Run) -> Iterator[tuple[str, float]]:
    """(caption, value) of every ok label of the run's prompt version and model, the newest
    override of a caption replacing its LLM value; streamed, never all in memory."""
    if run.prompt_version_id is None or run.llm_model is None:
        return
    newest = (
        select(LabelOverride.caption_id, func.max(LabelOverride.id).label("id"))
        .where(LabelOverride.prompt_version_id == run.prompt_version_id)
        .group_by(LabelOverride.caption_id)
        .subquery()
    )
    override = LabelOverride.__table__.alias("override")
    query = (
        select(Caption.text, func.coalesce(override.c.value, Label.value))
        .join(Caption, Caption.id == Label.caption_id)
        .outerjoin(newest, newest.c.caption_id == Label.caption_id)
        .outerjoin(override, override.c.id == newest.c.id)
        .where(
            Label.prompt_version_id == run.prompt_version_id,
            Label.model == run.llm_model,
            Label.parse_status == "ok",
            Label.value.is_not(None),
        )
        .execution_options(yield_per=_WARM_START_FETCH)
    )
    yield from session.execute(query)
