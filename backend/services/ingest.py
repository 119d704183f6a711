"""Trainer ingest: a reporter batch of metrics, labels, pair labels, caption counts and events.

A batch is applied in one transaction, exactly once per (run, batch id): its ``ingest_batches``
row is inserted first with ON CONFLICT DO NOTHING, so a replay (or a concurrent duplicate, which
PostgreSQL makes wait on the unique index) writes nothing. Every table is written with one bulk
statement per batch, never a row at a time (the ingest budget: >= 10k label rows/s), from one
list per column built straight from the records. Rows are sorted by
their unique key before upserts so that two runs ingesting the same captions on PostgreSQL take
their row locks in the same order and cannot deadlock.
"""

import hashlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from itertools import repeat
from typing import Any

from sqlalchemy import Table, and_, bindparam, func, not_, or_, select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.dialects.postgresql import ARRAY
from sqlalchemy.orm import Session

from backend.db.models import (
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
    utcnow,
)
from backend.db.session import rowcount
from backend.schemas.ingest import IngestBatchIn, IngestResult, MetricPoint
from backend.services.rollups import rollup_rows
from backend.services.runs import RESUME_FLOOR, note_progress
from oni_core.annotations import LabelRecord, PairLabelRecord

# Bound parameters per IN (...) list: under SQLite's and psycopg's limits, whatever the batch.
_CHUNK = 5_000
# Rows to insert: column name -> one value per row, every list as long.
Columns = dict[str, list[Any]]


@dataclass
class IngestError(ValueError):
    """A batch the schema accepts but this run cannot take; ``loc`` names the field at fault."""

    loc: tuple[str | int, ...]
    message: str

    def __str__(self) -> str:
        return self.message


def caption_hash(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def ingest(session: Session, run: Run, batch: IngestBatchIn) -> IngestResult:
    """Apply ``batch`` to ``run`` (the caller commits), or nothing if it was applied before."""
    done = session.scalar(
        select(IngestBatch.rows).where(
            IngestBatch.run_id == run.id, IngestBatch.batch_id == batch.batch_id
        )
    )
    if done is not None:
        return IngestResult(batch_id=batch.batch_id, applied=False, rows=done)
    prompt_version = _check_records(session, run, batch)
    # Rejected requests (the LLM server refused them) are counted by the annotator, not stored.
    labels = [r for r in batch.labels if r.status != "rejected"]
    pairs = [r for r in batch.pair_labels if r.status != "rejected"]
    rows = (
        len(batch.metrics) + len(labels) + len(pairs) + len(batch.caption_counts)
        + len(batch.events)
    )  # fmt: skip
    claimed = session.execute(
        _insert(session, IngestBatch.__table__)
        .values(run_id=run.id, batch_id=batch.batch_id, rows=rows, created_at=utcnow())
        .on_conflict_do_nothing(index_elements=["run_id", "batch_id"])
    )
    if rowcount(claimed) == 0:  # a concurrent request with the same batch id got there first
        return IngestResult(batch_id=batch.batch_id, applied=False, rows=rows)

    texts = {r.caption for r in labels} | set(batch.caption_counts)
    texts.update(c for r in pairs for c in (r.caption_a, r.caption_b))
    labelled = {r.caption for r in labels if r.status == "ok"}
    caption_ids = _caption_ids(session, texts, batch.caption_counts, labelled)
    # A resumed run trains the steps after its checkpoint again: those points are the stopped
    # attempt's already (services/runs.py resume_run).
    floor = run.config.get(RESUME_FLOOR)
    points = [p for p in batch.metrics if floor is None or p.env_step > floor]
    _insert_metrics(session, run, points)
    _upsert_labels(session, run, prompt_version, labels, caption_ids)
    _insert_pairs(session, run, prompt_version, pairs, caption_ids)
    _add_counts(session, run, batch.caption_counts, caption_ids)
    if batch.events:
        session.execute(  # few rows, and a JSON column: a plain executemany
            Event.__table__.insert(),
            [
                {"run_id": run.id, "kind": e.kind, "message": e.message, "payload": e.payload,
                 "created_at": utcnow()}
                for e in batch.events
            ],
        )  # fmt: skip
    note_progress(session, run, points)
    return IngestResult(batch_id=batch.batch_id, applied=True, rows=rows)


def _check_records(session: Session, run: Run, batch: IngestBatchIn) -> int | None:
    """The run's prompt version id, after checking every record against the run."""
    records: list[tuple[str, int, LabelRecord | PairLabelRecord]] = [
        ("labels", i, r) for i, r in enumerate(batch.labels)
    ]
    records += [("pair_labels", i, r) for i, r in enumerate(batch.pair_labels)]
    version = session.get(PromptVersion, run.prompt_version_id) if run.prompt_version_id else None
    for field, index, record in records:
        if record.run_id is not None and record.run_id != run.id:
            raise IngestError(
                ("body", field, index, "run_id"), f"record of run {record.run_id}, not {run.id}"
            )
        if record.status == "rejected":
            continue
        if version is None:
            raise IngestError(
                ("body", field, index, "prompt_version_id"),
                f"run {run.id} pins no prompt version, so it cannot store labels",
            )
        if record.prompt_version_id not in (None, version.id):
            raise IngestError(
                ("body", field, index, "prompt_version_id"),
                f"run {run.id} labels with prompt version {version.id}, "
                f"not {record.prompt_version_id}",
            )
        kind = "pair" if field == "pair_labels" else "label"
        if version.kind != kind:
            raise IngestError(
                ("body", field, index, "kind"),
                f"run {run.id}'s prompt version {version.id} is a {version.kind} prompt",
            )
    return version.id if version else None


def _insert(session: Session, table: Table) -> Any:
    """The dialect's INSERT, for ON CONFLICT (both SQLite and PostgreSQL spell it the same)."""
    dialect = session.get_bind().dialect.name
    return (postgresql.insert if dialect == "postgresql" else sqlite.insert)(table)


def _insert_rows(
    session: Session,
    table: Table,
    columns: Columns,
    on_conflict: Callable[[Any], Any] | None = None,
    returning: tuple[str, ...] = (),
) -> list[Any]:
    """One INSERT of many rows, ``on_conflict(insert)`` adding its ON CONFLICT clause; the
    ``returning`` columns of the rows it wrote.

    On PostgreSQL the rows travel as one array per column, unnested into the INSERT: one short
    statement whatever the row count (psycopg would otherwise run, or parse, a statement per
    row, and 10k labels took over a second). On SQLite they go to the driver's executemany as
    tuples: SQLAlchemy's own executemany spent more time building and converting 1,000
    parameter dicts than SQLite spent inserting them.
    """
    if not next(iter(columns.values()), None):
        return []
    insert = _insert(session, table)
    if session.get_bind().dialect.name == "postgresql":
        arrays = select(
            *(
                func.unnest(bindparam(f"rows_{c}", values, type_=ARRAY(table.c[c].type))).label(c)
                for c, values in columns.items()
            )
        )
        statement = insert.from_select(list(columns), arrays)
        statement = on_conflict(statement) if on_conflict else statement
        if returning:
            return list(session.execute(statement.returning(*(table.c[c] for c in returning))))
        session.execute(statement)
        return []
    statement = on_conflict(insert) if on_conflict else insert
    if returning:  # the driver's executemany returns no rows: SQLAlchemy's multi-row VALUES
        rows = [dict(zip(columns, row, strict=True)) for row in zip(*columns.values(), strict=True)]
        return list(session.execute(statement.returning(*(table.c[c] for c in returning)), rows))
    _executemany(session, table, statement, columns)
    return []


def _executemany(session: Session, table: Table, statement: Any, columns: Columns) -> None:
    """``statement`` run once per row by the DBAPI cursor, each value converted as SQLAlchemy
    would (its bind processor: datetimes become SQLite's text timestamps)."""
    dialect = session.get_bind().dialect
    compiled = statement.compile(dialect=dialect, column_keys=list(columns))
    count = len(next(iter(columns.values())))
    arrays: list[Iterable[Any]] = []
    for name in compiled.positiontup:
        if name in columns:
            process = table.c[name].type.dialect_impl(dialect).bind_processor(dialect)
            values = columns[name]
            arrays.append(list(map(process, values)) if process else values)
        elif name in table.c:  # a column default this path cannot evaluate
            raise ValueError(f"{table.name}.{name} needs a value in every row")
        else:  # a literal of the ON CONFLICT clause
            arrays.append(repeat(compiled.params[name], count))
    session.connection().exec_driver_sql(compiled.string, list(zip(*arrays, strict=True)))


def _chunks(items: Sequence[Any]) -> Iterator[Sequence[Any]]:
    for start in range(0, len(items), _CHUNK):
        yield items[start : start + _CHUNK]


def _caption_ids(
    session: Session, texts: Iterable[str], seen: dict[str, int], labelled: set[str]
) -> dict[str, int]:
    """Ids of the captions (inserted if new), their ``seen`` totals raised by ``seen`` and
    ``labelled`` set for those with an ``ok`` label in the batch (which _upsert_labels is sure to
    store: it replaces only parse failures): one upsert, which also takes the row locks in hash
    order."""
    by_hash = {caption_hash(t): t for t in texts}
    if not by_hash:
        return {}
    hashes = sorted(by_hash)
    texts = [by_hash[h] for h in hashes]
    table = Caption.__table__

    def upsert(insert: Any) -> Any:
        new, old = insert.excluded, table.c
        return insert.on_conflict_do_update(
            index_elements=["hash"],
            set_={"seen": old.seen + new.seen, "labelled": or_(old.labelled, new.labelled)},
            # A caption already labelled and only labelled again: no row rewritten.
            where=or_(new.seen > 0, and_(new.labelled, not_(old.labelled))),
        )

    written = _insert_rows(
        session,
        table,
        {
            "text": texts,
            "hash": hashes,
            "seen": [seen.get(t, 0) for t in texts],
            "labelled": [t in labelled for t in texts],
        },
        upsert,
        returning=("id", "hash"),
    )
    # New and re-counted captions came back from the upsert; the others (already stored, only
    # labelled) are looked up, in a later statement that sees rows other requests committed.
    ids = {by_hash[digest]: caption_id for caption_id, digest in written}
    for chunk in _chunks([h for h in hashes if by_hash[h] not in ids]):
        for caption_id, digest in session.execute(
            select(table.c.id, table.c.hash).where(table.c.hash.in_(chunk))
        ):
            ids[by_hash[digest]] = caption_id
    return ids


def _insert_metrics(session: Session, run: Run, points: list[MetricPoint]) -> None:
    """The points, and their sums added into the series' rollups (rollups.rollup_rows): one
    statement each, in the batch's transaction, so the rollups always equal the points."""
    if not points:
        return
    _insert_rows(
        session,
        Metric.__table__,
        {"run_id": [run.id] * len(points), "key": [p.key for p in points],
         "env_step": [p.env_step for p in points], "wall_time": [p.wall_time for p in points],
         "value": [p.value for p in points]},
    )  # fmt: skip
    table = MetricRollup.__table__
    postgres = session.get_bind().dialect.name == "postgresql"
    # Two-argument min/max: SQLite's scalar min()/max(), PostgreSQL's least()/greatest().
    smaller, larger = (func.least, func.greatest) if postgres else (func.min, func.max)

    def merge(insert: Any) -> Any:
        new, old = insert.excluded, table.c
        return insert.on_conflict_do_update(
            index_elements=["run_id", "key", "level", "bucket"],
            set_={
                **{c: old[c] + new[c] for c in ("n", "step_sum", "value_sum", "wall_sum")},
                **{c: smaller(old[c], new[c]) for c in ("step_min", "value_min", "wall_min")},
                **{c: larger(old[c], new[c]) for c in ("step_max", "value_max")},
            },
        )

    rollups = rollup_rows(run.id, [(p.key, p.env_step, p.wall_time, p.value) for p in points])
    _insert_rows(session, table, {c: [r[c] for r in rollups] for c in rollups[0]}, merge)


def _upsert_labels(
    session: Session,
    run: Run,
    prompt_version: int | None,
    labels: list[LabelRecord],
    caption_ids: dict[str, int],
) -> None:
    """Insert labels; on (caption, prompt version, model) conflict the stored row stays, except
    that an ``ok`` answer replaces a ``parse_failure``."""
    best: dict[tuple[int, str], LabelRecord] = {}
    for record in labels:
        key = (caption_ids[record.caption], record.model)
        # One row per key in a statement (PostgreSQL refuses to upsert a row twice in one).
        if key not in best or (record.status == "ok" and best[key].status != "ok"):
            best[key] = record
    if not best:
        return
    table = Label.__table__
    columns = (
        "value", "raw_response", "parse_status", "latency_ms", "run_id", "created_at", "mode",
        "failure",
    )  # fmt: skip

    def upgrade(insert: Any) -> Any:
        excluded = insert.excluded
        return insert.on_conflict_do_update(
            index_elements=["caption_id", "prompt_version_id", "model"],
            set_={column: excluded[column] for column in columns},
            where=(table.c.parse_status == "parse_failure") & (excluded.parse_status == "ok"),
        )

    keys, records = zip(*sorted(best.items()), strict=True)
    _insert_rows(
        session,
        table,
        {"caption_id": [caption_id for caption_id, _ in keys],
         "prompt_version_id": [prompt_version] * len(keys), "model": [m for _, m in keys],
         **_answer_columns(run, records), "value": [r.value for r in records]},
        upgrade,
    )  # fmt: skip


def _answer_columns(run: Run, records: Sequence[LabelRecord | PairLabelRecord]) -> Columns:
    """The columns labels and pair labels share."""
    return {
        "raw_response": [r.raw for r in records], "parse_status": [r.status for r in records],
        "latency_ms": [r.latency_s * 1000 for r in records], "run_id": [run.id] * len(records),
        "created_at": [r.created_at for r in records], "mode": [r.mode for r in records],
        "failure": [r.failure for r in records],
    }  # fmt: skip


def _insert_pairs(
    session: Session,
    run: Run,
    prompt_version: int | None,
    pairs: list[PairLabelRecord],
    caption_ids: dict[str, int],
) -> None:
    if pairs:
        _insert_rows(
            session,
            PairLabel.__table__,
            {"caption_a_id": [caption_ids[r.caption_a] for r in pairs],
             "caption_b_id": [caption_ids[r.caption_b] for r in pairs],
             "prompt_version_id": [prompt_version] * len(pairs), "model": [r.model for r in pairs],
             "preference": [r.preference for r in pairs], **_answer_columns(run, pairs)},
        )  # fmt: skip


def _add_counts(
    session: Session, run: Run, counts: dict[str, int], caption_ids: dict[str, int]
) -> None:
    if not counts:
        return
    deltas = sorted((caption_ids[c], n) for c, n in counts.items())
    stats = CaptionStat.__table__
    _insert_rows(
        session,
        stats,
        {
            "run_id": [run.id] * len(deltas),
            "caption_id": [caption_id for caption_id, _ in deltas],
            "count": [n for _, n in deltas],
        },
        lambda insert: insert.on_conflict_do_update(
            index_elements=["run_id", "caption_id"],
            set_={"count": stats.c.count + insert.excluded["count"]},
        ),
    )
