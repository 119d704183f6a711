"""The runs table's search, sort and keyset pages (``GET /api/runs``).

A query is terms that must all match (``RunListQuery.q`` documents them). Config fields and tags
live in JSON columns, whose operators differ between SQLite and PostgreSQL: ``_JsonSql`` is the
one place that knows both.
"""

import json
import math
import re
import shlex
from dataclasses import dataclass
from typing import Any

from sqlalchemy import (
    Float,
    Select,
    and_,
    case,
    cast,
    func,
    not_,
    or_,
    select,
    true,
    tuple_,
)
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import Session, defer, lazyload
from sqlalchemy.sql.elements import ColumnElement, SQLColumnExpression

from backend.db.models import Run, RunGroup
from backend.schemas.common import SQL_INT_MAX
from backend.schemas.runs import RunListQuery, decode_cursor, encode_cursor
from backend.services.errors import FieldError

# A float sort's stand-in for "no value": below every finite value, so such runs come last in
# descending order; a cursor carries it like any other value. A run without an ETA comes last in
# either order: its stand-in is above every value ascending and MISSING descending.
MISSING = -1e300
NO_ETA = 1e300
TERM = re.compile(
    r"^(?P<key>[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z0-9_]+)*)(?P<op>:|!=|>=|<=|=|>|<)(?P<value>.*)$",
    re.S,
)  # noqa: E501
COMPARE = {
    "=": lambda a, b: a == b, "!=": lambda a, b: a != b, ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b, "<": lambda a, b: a < b, "<=": lambda a, b: a <= b,
}  # fmt: skip
# Run fields by search name: the column and, for a number, the largest its SQL type holds.
FIELDS: dict[str, tuple[Any, int | None]] = {
    "task": (Run.task, None), "method": (Run.method, None), "status": (Run.status, None),
    "model": (Run.llm_model, None), "prompt": (Run.prompt_version_id, SQL_INT_MAX),
    "group": (Run.group_id, SQL_INT_MAX), "seed": (Run.seed, SQL_INT_MAX),
    "id": (Run.id, SQL_INT_MAX), "env_steps": (Run.env_steps, 2**63 - 1),
}  # fmt: skip


class SearchError(FieldError):
    def __init__(self, message: str) -> None:
        super().__init__("q", message, 422)


def like_pattern(text: str) -> str:
    """``%text%`` with LIKE's wildcards matching themselves (escape character ``\\``)."""
    escaped = text.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")
    return f"%{escaped}%"


@dataclass(frozen=True)
class _JsonSql:
    dialect: str

    def _path(self, key: str) -> str:
        return "$." + key  # keys are checked identifiers (TERM), dotted for nesting

    def has_tag(self, column: Any, tag: str) -> ColumnElement[bool]:
        if self.dialect == "postgresql":
            return cast(column, JSONB).contains([tag])
        # The list's text holds the tag as json.dumps writes it, quotes included, and a tag has
        # no quote of its own (schemas.runs.Tag): a substring test is exact, and 5x cheaper
        # than json_each over 10k runs.
        return func.instr(column, json.dumps(tag)) > 0

    def stored_number(self, column: Any, key: str) -> ColumnElement[float]:
        """A field this backend writes as a number (``runs.summary``): one read, no type test."""
        if self.dialect == "postgresql":
            return cast(column[tuple(key.split("."))].as_string(), Float)
        return func.json_extract(column, self._path(key))

    def number(self, column: Any, key: str) -> ColumnElement[float]:
        """The field as a float where it is a JSON number, else NULL (never a cast error)."""
        if self.dialect == "postgresql":
            field = column[tuple(key.split("."))]
            return case(
                (func.json_typeof(field) == "number", cast(field.as_string(), Float)),
                else_=None,
            )
        path = self._path(key)
        return case(
            (
                func.json_type(column, path).in_(("integer", "real")),
                func.json_extract(column, path),
            ),
            else_=None,
        )

    def text(self, column: Any, key: str) -> ColumnElement[str]:
        if self.dialect == "postgresql":
            field = column[tuple(key.split("."))]
            return case((func.json_typeof(field) == "string", field.as_string()), else_=None)
        path = self._path(key)
        return case((func.json_type(column, path) == "text", func.json_extract(column, path)))

    def boolean(self, column: Any, key: str) -> ColumnElement[str]:
        """'true' / 'false' where the field is a JSON boolean, else NULL."""
        if self.dialect == "postgresql":
            field = column[tuple(key.split("."))]
            return case((func.json_typeof(field) == "boolean", field.as_string()), else_=None)
        return case(
            (func.json_type(column, self._path(key)).in_(("true", "false")),
             func.json_type(column, self._path(key))),
        )  # fmt: skip


def has_tag(dialect: str, column: Any, tag: str) -> ColumnElement[bool]:
    """Whether the JSON list of tags ``column`` holds ``tag`` (runs' and groups')."""
    return _JsonSql(dialect).has_tag(column, tag)


def _tagged(sql: _JsonSql, tag: str) -> ColumnElement[bool]:
    """The run or its seed group carries ``tag``: tagging a sweep once finds all its seeds."""
    groups = select(RunGroup.id).where(sql.has_tag(RunGroup.tags, tag))
    # IS NOT NULL first: a group-less run's IN is NULL, which NOT would keep NULL (unmatched).
    in_group = and_(Run.group_id.is_not(None), Run.group_id.in_(groups))
    return or_(sql.has_tag(Run.tags, tag), in_group)


def _number(value: str) -> float | None:
    try:
        number = float(value)
    except ValueError:
        return None
    return number if math.isfinite(number) else None


def _field_term(sql: _JsonSql, key: str, op: str, value: str) -> ColumnElement[bool]:
    if key == "name":
        if op not in (":", "=", "!="):
            raise SearchError(f"name takes : or != (a part of the name), not {op}")
        match = Run.name.ilike(like_pattern(value), escape="\\")
        return not_(match) if op == "!=" else match
    if key == "tag":
        if op not in (":", "=", "!="):
            raise SearchError(f"tag takes : or !=, not {op}")
        found = _tagged(sql, value)
        return not_(found) if op == "!=" else found
    column, largest = FIELDS[key]
    op = "=" if op == ":" else op
    if largest is not None:
        number = _number(value)
        if number is None or number != int(number) or abs(number) > largest:
            raise SearchError(f"{key} is a whole number up to {largest}, not {value!r}")
        return COMPARE[op](column, int(number))
    if op not in ("=", "!="):
        raise SearchError(f"{key} takes : or !=, not {op}")
    return COMPARE[op](column, value)


def _config_term(sql: _JsonSql, key: str, op: str, value: str) -> ColumnElement[bool]:
    if op == ":":
        raise SearchError(
            f"unknown field {key!r}; a config field compares with = != < <= > >= (e.g. beta>0.1)"
        )
    key = key.removeprefix("config.")
    number = _number(value)
    if number is not None:
        return COMPARE[op](sql.number(Run.config, key), number)
    if op not in ("=", "!="):
        raise SearchError(f"{key}{op}{value}: {op} compares numbers")
    if value in ("true", "false"):
        return COMPARE[op](sql.boolean(Run.config, key), value)
    return COMPARE[op](sql.text(Run.config, key), value)


def search_condition(dialect: str, q: str) -> ColumnElement[bool]:
    """The WHERE condition of the search terms ``q``; SearchError names the bad term."""
    sql = _JsonSql(dialect)
    try:
        terms = shlex.split(q)
    except ValueError as err:
        raise SearchError(f"cannot read the search: {err}") from err
    conditions: list[ColumnElement[bool]] = []
    for term in terms:
        if "\x00" in term:
            raise SearchError("the search must not contain NUL characters")
        match = TERM.match(term)
        if match is None:  # a bare word: in the name, or a tag
            conditions.append(
                or_(Run.name.ilike(like_pattern(term), escape="\\"), _tagged(sql, term))
            )
            continue
        key, op, value = match["key"], match["op"], match["value"]
        if value == "":
            raise SearchError(f"{term!r} has no value")
        if key in FIELDS or key in ("name", "tag"):
            conditions.append(_field_term(sql, key, op, value))
        else:
            conditions.append(_config_term(sql, key, op, value))
    return and_(true(), *conditions)


def sort_key(dialect: str, sort: str, order: str = "desc") -> SQLColumnExpression[Any]:
    """The value a sort orders by; ``order`` places a run without an ETA last either way."""
    sql = _JsonSql(dialect)
    if sort in ("reward_last", "reward_best", "success_last"):
        metric, field = sort.rsplit("_", 1)
        return func.coalesce(sql.stored_number(Run.summary, f"{metric}.{field}"), MISSING)
    if sort == "fps":
        return func.coalesce(sql.stored_number(Run.summary, "fps.last"), MISSING)
    if sort == "progress":
        steps = func.nullif(sql.number(Run.config, "steps"), 0)
        return func.coalesce(cast(Run.env_steps, Float) / steps, MISSING)
    if sort == "eta":  # what the table shows: the steps left at the newest FPS, while running
        fps = func.nullif(sql.stored_number(Run.summary, "fps.last"), 0)
        left = sql.number(Run.config, "steps") - cast(Run.env_steps, Float)
        eta = case((left < 0, 0.0), else_=left) / fps
        none = NO_ETA if order == "asc" else MISSING
        return case((Run.status == "running", func.coalesce(eta, none)), else_=none)
    return {"created": Run.id, "name": Run.name, "status": Run.status, "task": Run.task,
            "method": Run.method, "env_steps": Run.env_steps}[sort]  # fmt: skip


def list_runs(session: Session, query: RunListQuery) -> tuple[list[Run], str | None]:
    """One page of runs in the query's order, and the cursor of the next page (None: the last)."""
    dialect = session.get_bind().dialect.name
    # The page shows neither the Slurm script nor the pinned prompt version (a joined load by
    # default): leaving them out is a fifth of the page's ORM work.
    stmt: Select[Run] = select(Run).options(defer(Run.script), lazyload(Run.prompt_version))
    if query.q:
        stmt = stmt.where(search_condition(dialect, query.q))
    if query.status:
        stmt = stmt.where(Run.status.in_(query.status))
    if query.group_id is not None:
        stmt = stmt.where(Run.group_id == query.group_id)
    if query.task is not None:
        stmt = stmt.where(Run.task == query.task)
    if query.method is not None:
        stmt = stmt.where(Run.method == query.method)
    sql = _JsonSql(dialect)
    for tag in query.tag or []:
        stmt = stmt.where(_tagged(sql, tag))
    if query.archived == "hide":
        stmt = stmt.where(Run.archived_at.is_(None))
    elif query.archived == "only":
        stmt = stmt.where(Run.archived_at.is_not(None))

    key = sort_key(dialect, query.sort, query.order)
    descending = query.order == "desc"
    if query.cursor is not None:
        position = tuple_(key, Run.id)
        start = tuple_(*decode_cursor(query.cursor, query.sort, query.order))
        stmt = stmt.where(position < start if descending else position > start)
    if query.sort == "created":
        order = [Run.id.desc() if descending else Run.id.asc()]
    else:
        order = [key.desc(), Run.id.desc()] if descending else [key.asc(), Run.id.asc()]
    rows = list(session.execute(stmt.add_columns(key).order_by(*order).limit(query.limit + 1)))
    page = rows[: query.limit]
    if len(rows) <= query.limit:
        return [r[0] for r in page], None
    last_run, last_key = page[-1]
    return [r[0] for r in page], encode_cursor(query.sort, query.order, last_key, last_run.id)
