"""A run's own labels, read back from SQL when its trainer starts again (a reliability rule).

A resumed trainer takes its earlier answers from its run dir's ``labels.jsonl``; SQL holds every
one the backend acknowledged, so it also brings them back when that file is gone or behind (a
Slurm requeue on another node, a run dir restored from a backup). Only ``ok`` labels: a parse
failure carries no value to put in the hash table.
"""

from collections.abc import Iterator

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Caption, Label, Run

FETCH_ROWS = 5_000  # rows per round trip of the streamed query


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
