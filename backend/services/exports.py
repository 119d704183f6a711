"""Full-resolution exports of runs: metric points, episode records, labels, pair labels, caption
counts, and every caption of a caption-browser search; as CSV or JSON lines, streamed.

An export is read in keyset chunks of ``CHUNK_ROWS`` rows, each in its own short session: no
transaction or pooled connection is held while a slow client downloads a 10M-point table (a
server-side cursor would pin one for the whole response, and enough of them would starve every
other request), and SQLite and PostgreSQL run the same statements. Each chunk starts where the
previous one ended on an index order, so a chunk costs the same at the end of a table as at its
start. A metrics or episodes export reads the points stored when it started (ids up to the
newest one then): rows a live run adds meanwhile are left for the next export.
"""

import csv
import io
import json
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import and_, exists, func, select, tuple_
from sqlalchemy.orm import Session, aliased, sessionmaker

from backend.db.models import Caption, CaptionStat, Label, LabelOverride, Metric, PairLabel
from backend.schemas.captions import MAX_PAGE, CaptionQuery
from backend.schemas.exports import ExportFormat, RunExportKind
from backend.services.captions import search_captions

MEDIA_TYPES = {"csv": "text/csv; charset=utf-8", "jsonl": "application/x-ndjson"}
CHUNK_ROWS = 20_000

# The fields of an episode record in metrics.jsonl (trainer/observers.py, MetricsRecorder):
# Sample Factory's episodic statistics, then trainer/envs/stats.py STAT_FIELDS (a unit test keeps
# the two lists in step; the backend does not import the trainer's NetHack code). Ingest stores
# a record as one point per field, all with the record's env_step and wall_time.
EPISODE_KEYS = (
    "reward", "len", "true_objective",
    "experience_level", "dungeon_level", "max_dungeon_level", "gold", "score", "scout",
    "squares_visited", "kills", "gold_pickups", "episode_length", "success", "death",
)  # fmt: skip

METRIC_COLUMNS = ("run_id", "key", "env_step", "wall_time", "value")
EPISODE_COLUMNS = ("run_id", "env_step", "wall_time", *EPISODE_KEYS)
LABEL_COLUMNS = (
    "run_id", "label_id", "caption_id", "caption", "seen", "prompt_version_id", "model", "value",
    "parse_status", "raw_response", "latency_ms", "created_at",
    "override_value", "override_author", "override_note", "override_at",
)  # fmt: skip
PAIR_COLUMNS = (
    "run_id", "pair_id", "caption_a_id", "caption_a", "caption_b_id", "caption_b",
    "prompt_version_id", "model", "preference", "parse_status", "raw_response", "latency_ms",
    "created_at",
)  # fmt: skip
CAPTION_COLUMNS = ("run_id", "caption_id", "caption", "count", "seen")

Row = tuple[Any, ...]
Factory = sessionmaker[Session]


@dataclass(frozen=True)
class Export:
    """What a response streams: its columns and a generator of row chunks."""

    columns: tuple[str, ...]
    chunks: Iterator[list[Row]]


def run_export(
    factory: Factory, kind: RunExportKind, run_ids: Sequence[int], keys: Sequence[str] = ()
) -> Export:
    """One table over the runs, run by run in the order given."""
    columns, table = {
        "metrics": (METRIC_COLUMNS, lambda run_id: _metrics(factory, run_id, keys)),
        "episodes": (EPISODE_COLUMNS, lambda run_id: _episodes(factory, run_id)),
        "labels": (LABEL_COLUMNS, lambda run_id: _chunks(factory, _labels(run_id), 0)),
        "pairs": (PAIR_COLUMNS, lambda run_id: _chunks(factory, _pairs(run_id), 0)),
        "captions": (CAPTION_COLUMNS, lambda run_id: _chunks(factory, _captions(run_id), 0)),
    }[kind]
    return Export(columns, (chunk for run_id in run_ids for chunk in table(run_id)))


def caption_search_export(factory: Factory, query: CaptionQuery) -> Export:
    """Every caption a caption-browser search finds, in its order, one row per label in the
    query's label scope (a caption without one: one row with empty label fields), each with the
    override in force for the label's caption and prompt version."""
    return Export(LABEL_COLUMNS, _caption_search(factory, query))


def encode(export: Export, fmt: ExportFormat) -> Iterator[bytes]:
    """The export as bytes, one piece per chunk (CSV: a header line first)."""
    if fmt == "csv":
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(export.columns)
        yield buffer.getvalue().encode()
        for chunk in export.chunks:
            buffer.seek(0)
            buffer.truncate()
            writer.writerows(chunk)
            yield buffer.getvalue().encode()
        return
    columns = export.columns
    for chunk in export.chunks:
        lines = [json.dumps(_json_record(columns, row), default=str) for row in chunk]
        yield ("\n".join(lines) + "\n").encode()


def _json_record(columns: tuple[str, ...], row: Row) -> dict[str, Any]:
    # JSON has no NaN: a non-finite value is null, as in the metrics API. An episode record
    # lists only the fields it has.
    return {
        c: None if isinstance(v, float) and not math.isfinite(v) else v
        for c, v in zip(columns, row, strict=True)
        if v is not None or c not in EPISODE_KEYS
    }


# A chunk reader: (session, position after which to read) -> (output rows, the position after
# the last row read, whether the chunk was full so that more may follow).
Reader = Callable[[Session, Any], tuple[list[Any], Any, bool]]


def _chunks(factory: Factory, read: Reader, start: Any) -> Iterator[list[Any]]:
    """Keyset chunks, each read in a session of its own."""
    after = start
    while True:
        with factory() as session:
            rows, after, full = read(session, after)
        if rows:
            yield rows
        if not full:
            return


def _newest_metric_id(factory: Factory, run_id: int) -> int:
    with factory() as session:
        return session.scalar(select(func.max(Metric.id)).where(Metric.run_id == run_id)) or 0


def _metrics(factory: Factory, run_id: int, keys: Sequence[str]) -> Iterator[list[Row]]:
    where = [Metric.run_id == run_id, Metric.id <= _newest_metric_id(factory, run_id)]
    if keys:
        where.append(Metric.key.in_(keys))

    def read(session: Session, after: Row | None) -> tuple[list[Row], Any, bool]:
        # The order of ix_metrics_run_key_step (SQLite's index ends in the rowid, the id). The
        # (key, env_step) bound repeats the row comparison in a form PostgreSQL's index scan can
        # start from; the full comparison then skips the ties already sent.
        bound = [] if after is None else [
            tuple_(Metric.key, Metric.env_step) >= tuple_(*after[:2]),
            tuple_(Metric.key, Metric.env_step, Metric.id) > tuple_(*after),
        ]  # fmt: skip
        points = session.execute(
            select(Metric.key, Metric.env_step, Metric.wall_time, Metric.value, Metric.id)
            .where(*where, *bound)
            .order_by(Metric.key, Metric.env_step, Metric.id)
            .limit(CHUNK_ROWS)
        ).all()
        rows = [(run_id, p.key, p.env_step, p.wall_time, p.value) for p in points]
        last = (points[-1].key, points[-1].env_step, points[-1].id) if points else after
        return rows, last, len(points) == CHUNK_ROWS

    return _chunks(factory, read, None)


def _episodes(factory: Factory, run_id: int) -> Iterator[list[Row]]:
    """Episode records: consecutive points (in ingest order) with episode keys and the same
    env_step and wall_time are one record."""
    newest = _newest_metric_id(factory, run_id)
    column = {key: i for i, key in enumerate(EPISODE_COLUMNS)}

    def read(session: Session, after: int) -> tuple[list[Any], Any, bool]:
        points = session.execute(
            select(Metric.id, Metric.key, Metric.env_step, Metric.wall_time, Metric.value)
            .where(
                Metric.run_id == run_id,
                Metric.key.in_(EPISODE_KEYS),
                Metric.id > after,
                Metric.id <= newest,
            )
            .order_by(Metric.id)
            .limit(CHUNK_ROWS)
        ).all()
        return list(points), points[-1].id if points else after, len(points) == CHUNK_ROWS

    record: list[Any] | None = None
    for points in _chunks(factory, read, 0):
        done = []
        for point in points:
            if record is None or (record[1], record[2]) != (point.env_step, point.wall_time):
                if record is not None:
                    done.append(tuple(record))
                record = [run_id, point.env_step, point.wall_time] + [None] * len(EPISODE_KEYS)
            record[column[point.key]] = point.value
        if done:
            yield done
    if record is not None:  # the newest record is held back until no chunk can add to it
        yield [tuple(record)]


def _labels(run_id: int) -> Reader:
    override, newer = aliased(LabelOverride), aliased(LabelOverride)
    # The newest override of the label's (caption, prompt version), if any.
    in_force = and_(
        override.caption_id == Label.caption_id,
        override.prompt_version_id == Label.prompt_version_id,
        ~exists().where(
            newer.caption_id == override.caption_id,
            newer.prompt_version_id == override.prompt_version_id,
            newer.id > override.id,
        ),
    )

    def read(session: Session, after: int) -> tuple[list[Row], Any, bool]:
        found = session.execute(
            select(Label, Caption.text, Caption.seen, override)
            .join(Caption, Caption.id == Label.caption_id)
            .outerjoin(override, in_force)
            .where(Label.run_id == run_id, Label.id > after)
            .order_by(Label.id)
            .limit(CHUNK_ROWS)
        ).all()
        rows = [_label_row(r[0], r[0].caption_id, r.text, r.seen, r[3]) for r in found]
        return rows, found[-1][0].id if found else after, len(found) == CHUNK_ROWS

    return read


def _pairs(run_id: int) -> Reader:
    a, b = aliased(Caption), aliased(Caption)

    def read(session: Session, after: int) -> tuple[list[Row], Any, bool]:
        found = session.execute(
            select(PairLabel, a.text.label("a"), b.text.label("b"))
            .join(a, a.id == PairLabel.caption_a_id)
            .join(b, b.id == PairLabel.caption_b_id)
            .where(PairLabel.run_id == run_id, PairLabel.id > after)
            .order_by(PairLabel.id)
            .limit(CHUNK_ROWS)
        ).all()
        rows = [
            (run_id, p.id, p.caption_a_id, r.a, p.caption_b_id, r.b, p.prompt_version_id,
             p.model, p.preference, p.parse_status, p.raw_response, p.latency_ms,
             p.created_at.isoformat())
            for r in found
            for p in (r.PairLabel,)
        ]  # fmt: skip
        return rows, rows[-1][1] if rows else after, len(found) == CHUNK_ROWS

    return read


def _captions(run_id: int) -> Reader:
    def read(session: Session, after: int) -> tuple[list[Row], Any, bool]:
        found = session.execute(
            select(CaptionStat.caption_id, Caption.text, CaptionStat.count, Caption.seen)
            .join(Caption, Caption.id == CaptionStat.caption_id)
            .where(CaptionStat.run_id == run_id, CaptionStat.caption_id > after)
            .order_by(CaptionStat.caption_id)
            .limit(CHUNK_ROWS)
        ).all()
        rows = [(run_id, r.caption_id, r.text, r.count, r.seen) for r in found]
        return rows, rows[-1][1] if rows else after, len(found) == CHUNK_ROWS

    return read


def _caption_search(factory: Factory, query: CaptionQuery) -> Iterator[list[Row]]:
    """The caption browser's own pages (its filters, plans and order), walked to the end."""

    def read(session: Session, cursor: str | None) -> tuple[list[Row], Any, bool]:
        page = search_captions(session, query.model_copy(update={"limit": MAX_PAGE,
                                                                  "cursor": cursor}))  # fmt: skip
        overrides = _overrides(session, [caption.id for caption in page.items])
        rows: list[Row] = []
        for caption in page.items:
            rows += [
                _label_row(label, caption.id, caption.text, caption.seen,
                           overrides.get((caption.id, label.prompt_version_id)))
                for label in caption.labels
            ]  # fmt: skip
            if not caption.labels:
                rows.append(_bare_caption_row(caption.id, caption.text, caption.seen,
                                              caption.override))  # fmt: skip
        return rows, page.next_cursor, page.next_cursor is not None

    return _chunks(factory, read, query.cursor)


def _overrides(
    session: Session, caption_ids: Sequence[int]
) -> dict[tuple[int, int], LabelOverride]:
    """The newest override of each (caption, prompt version) of these captions."""
    newest: dict[tuple[int, int], LabelOverride] = {}
    if not caption_ids:
        return newest
    for override in session.scalars(
        select(LabelOverride)
        .where(LabelOverride.caption_id.in_(caption_ids))
        .order_by(LabelOverride.id.desc())
    ):
        newest.setdefault((override.caption_id, override.prompt_version_id), override)
    return newest


def _override_fields(override: Any) -> Row:
    if override is None:
        return (None, None, None, None)
    return (override.value, override.author, override.note, override.created_at.isoformat())


def _label_row(label: Any, caption_id: int, text: str, seen: int, override: Any) -> Row:
    return (
        label.run_id, label.id, caption_id, text, seen, label.prompt_version_id,
        label.model, label.value, label.parse_status, label.raw_response, label.latency_ms,
        label.created_at.isoformat(), *_override_fields(override),
    )  # fmt: skip


def _bare_caption_row(caption_id: int, text: str, seen: int, override: Any) -> Row:
    prompt_version_id = override.prompt_version_id if override is not None else None
    return (
        None, None, caption_id, text, seen, prompt_version_id, *(None,) * 6,
        *_override_fields(override),
    )  # fmt: skip
