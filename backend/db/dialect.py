"""What the read paths do differently on SQLite and PostgreSQL, in one place: services ask for a
purpose (settings for a page query, a literal substring test, the text index's candidates, a
membership test on many ids) and do not test the dialect themselves."""

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, cast

from sqlalchemy import (
    ColumnElement,
    Integer,
    Select,
    SQLColumnExpression,
    any_,
    column,
    literal,
    literal_column,
    select,
    table,
    text,
)
from sqlalchemy.dialects.postgresql import ARRAY
from sqlalchemy.orm import Session

from backend.db.models import Caption

if TYPE_CHECKING:
    import psycopg

# SQLite's FTS5 trigram index of captions.text (migration 0005); rowid is the caption id.
_caption_search = table("caption_search", column("rowid"))


def name(session: Session) -> str:
    return session.get_bind().dialect.name


def for_page_queries(session: Session) -> None:
    """Settings for the rest of the transaction, for queries that stop after a page of rows.

    PostgreSQL: parallel workers each run ahead of their Gather Merge and together scan far
    more than one LIMIT walk needs (q=door&label=unlabelled over 1M captions: 26,670 label probes
    instead of ~1,600, 700-970 ms instead of 36-58 ms). And JIT: the planner costs a LIMIT walk
    as a share of a whole-index scan, which passes jit_above_cost for filtered walks, and then
    compiles the plan's expressions for every request (~30-100 ms of a 5-20 ms query)."""
    if name(session) == "postgresql":
        # set_config(..., true) is SET LOCAL (undone at the transaction's end): one round trip.
        session.execute(
            text(
                "SELECT set_config('max_parallel_workers_per_gather', '0', true), "
                "set_config('jit', 'off', true)"
            )
        )


def contains_pattern(term: str) -> str:
    """A LIKE pattern (escape character ``\\``) matching ``term`` literally, anywhere."""
    escaped = term.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")
    return f"%{escaped}%"


def contains(dialect: str, value: SQLColumnExpression[str], term: str) -> ColumnElement[bool]:
    """The exact search: ILIKE on PostgreSQL; LIKE on SQLite, which folds ASCII case as the
    ``lower() LIKE lower()`` that SQLAlchemy's ilike writes there does, at half the cost."""
    pattern = contains_pattern(term)
    if dialect == "sqlite":
        return value.like(pattern, escape="\\")
    return value.ilike(pattern, escape="\\")


def fts_phrase(term: str) -> str:
    """An FTS5 query matching ``term`` as one phrase: with the trigram tokenizer, a substring."""
    return '"' + term.replace('"', '""') + '"'


def text_index_matches(dialect: str, term: str, limit: int) -> Select[int]:
    """Up to ``limit`` ids of captions that may contain ``term``, from the text index (SQLite:
    FTS5, PostgreSQL: the pg_trgm GIN index of 0003): a superset of the exact matches (FTS5
    folds non-ASCII case too), never missing one."""
    if dialect == "sqlite":
        matches = select(_caption_search.c.rowid).where(
            literal_column("caption_search").op("MATCH")(fts_phrase(term))
        )
    else:
        matches = select(Caption.id).where(contains(dialect, Caption.text, term))
    return matches.limit(limit)


def id_in(
    dialect: str, ids_of: SQLColumnExpression[int], ids: Sequence[int]
) -> ColumnElement[bool]:
    """``ids_of IN ids`` for up to thousands of ids. PostgreSQL: one array parameter (= ANY),
    since a parameter per id cost more to plan (18 ms for 4,400) than the lookups did."""
    if dialect == "postgresql":
        return ids_of == any_(literal(list(ids), ARRAY(Integer)))
    return ids_of.in_(ids)


def candidate_cap(dialect: str, cap: int) -> int:
    """How many text-index candidates a page filters and sorts instead of walking the sort index.
    PostgreSQL reads each candidate's heap row twice (the GIN index's recheck, then the page
    query's lookup by id), ~50 us a candidate against ~3 us a caption walked on index entries
    (q=You kill&sort=text: 4,396 candidates took 260 ms, the walk to a page 32 ms, under the same
    load); FTS5 hands SQLite its candidates from the index alone."""
    return cap if dialect == "sqlite" else cap // 5


def number_rows(session: Session, query: Select[Any]) -> Sequence[Sequence[Any]]:
    """The rows of a Core query whose columns are plain numbers (the curves' bucket aggregates),
    without the ORM's or the Result's per-row processing. PostgreSQL sends them in binary
    format: parsing the text of 2,000 x 5 floats a series was a quarter of ten series' time, and
    ten 40k-point series took 0.82 of the time this way (docs/benchmarks.md, 2026-12-22)."""
    connection = session.connection()
    if connection.dialect.name != "postgresql":
        return connection.execute(query).all()
    compiled = query.compile(
        dialect=connection.dialect, compile_kwargs={"render_postcompile": True}
    )
    raw = cast("psycopg.Connection[Any]", connection.connection.dbapi_connection)
    with raw.cursor(binary=True) as cursor:
        cursor.execute(compiled.string, compiled.params)
        return cursor.fetchall()
