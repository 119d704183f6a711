"""The caption browser: filtered, keyset-paginated caption pages with their labels and overrides,
and the captions whose labels flipped between two prompt versions.

Every filter is an EXISTS on an index (labels (caption_id, prompt_version_id, model), label
overrides (caption_id, prompt_version_id), caption_stats (run_id, caption_id)), so a page walks
captions in sort order and stops after ``limit`` matches; nothing aggregates per request. The
exception is "unlabelled" with no prompt version or model: the caption's own ``labelled`` flag,
whose partial indexes hold only the captions without an ``ok`` label (migration 0011).

Text search (a literal, case-insensitive substring) picks one of two plans per page. Both sort
indexes hold the text, so a walk tests LIKE on index entries. If the next ``DENSE_WINDOW``
captions in sort order hold at least ``1 / WALK_REACH`` of a page of matches, the term is common
there and the walk finds the page soon. Otherwise the text index (SQLite: the FTS5 trigram table
of migration 0005; PostgreSQL: the pg_trgm GIN index) is asked for up to a cap of matches
(``CANDIDATE_CAP``, less on PostgreSQL: ``dialect.candidate_cap``): if that many are not there,
only they are filtered and sorted (a rare term, which a walk would look for in every caption);
if they are, the walk runs anyway (a common term thinned out by selective filters or clustered
in text order), since its filters cost only on rows that match the text. The literal LIKE is the
exact check in every plan; terms shorter than a trigram always walk. What the two databases do
differently is in ``backend.db.dialect``.
"""

from collections.abc import Sequence
from typing import Any

from sqlalchemy import (
    ColumnElement,
    Select,
    SQLColumnExpression,
    and_,
    case,
    exists,
    func,
    not_,
    or_,
    select,
    tuple_,
)
from sqlalchemy.orm import Session, aliased

from backend.db import dialect
from backend.db.models import Caption, CaptionStat, Label, LabelOverride
from backend.schemas.captions import (
    CaptionOut,
    CaptionPage,
    CaptionQuery,
    CaptionSort,
    ChangedCaption,
    ChangedLabelsPage,
    LabelChange,
    LabelOut,
    OverrideOut,
    Page,
    decode_cursor,
    encode_cursor,
)

# A label value at or above this is "helpful" (FOO); soft labels in score mode are P(FOO).
HELPFUL = 0.5
# How many captions ahead in sort order a search looks for a page of matches of its term.
DENSE_WINDOW = 5000
# A window holding half a page walks on: a page is then about two windows away, which costs less
# than the text index's candidates (q=newt&sort=text: 49 matches in the first window, 6,642
# captions walked for a page; the text index had 12k matches to fetch first).
WALK_REACH = 2
# Up to this many text matches, fetching them all and sorting beats walking the sort index.
CANDIDATE_CAP = 5000
# Trigram indexes cannot look up shorter terms.
MIN_INDEXED_CHARS = 3


def label_class(value: SQLColumnExpression[float | None]) -> ColumnElement[int]:
    """-1 no label (a parse failure), 1 helpful, 0 not: the classes a label flips between."""
    return case((value.is_(None), -1), (value >= HELPFUL, 1), else_=0)


def search_captions(session: Session, query: CaptionQuery) -> CaptionPage:
    dialect.for_page_queries(session)
    stmt = select(Caption)
    if query.run_id is not None:
        stmt = stmt.where(_seen_or_labelled_by(query.run_id))
    scope = _label_scope(query.prompt_version_id, query.model)
    of_caption = Label.caption_id == Caption.id
    if query.parse_status is not None:
        stmt = stmt.where(
            exists().where(of_caption, *scope, Label.parse_status == query.parse_status)
        )
    elif query.label is None and scope:
        stmt = stmt.where(exists().where(of_caption, *scope))
    if query.label is not None:
        stmt = stmt.where(_label_filter(query.label, scope, query.prompt_version_id))
    if query.q is None:
        captions, next_cursor = _page(session, stmt, query)
    else:
        captions, next_cursor = _search_page(session, stmt, query, query.q)
    labels = _labels_of(session, [c.id for c in captions], scope)
    overrides = _newest_overrides(session, [c.id for c in captions], query.prompt_version_id)
    return CaptionPage(
        items=[_caption_out(c, labels.get(c.id, []), overrides.get(c.id)) for c in captions],
        next_cursor=next_cursor,
    )


def get_caption(
    session: Session, caption_id: int, prompt_version_id: int | None = None
) -> CaptionOut | None:
    caption = session.get(Caption, caption_id)
    if caption is None:
        return None
    labels = _labels_of(session, [caption_id], _label_scope(prompt_version_id, None)).get(
        caption_id, []
    )
    override = _newest_overrides(session, [caption_id], prompt_version_id).get(caption_id)
    return _caption_out(caption, labels, override)


def changed_labels(
    session: Session, version_id: int, against_id: int, model: str | None, page: Page
) -> ChangedLabelsPage:
    """Captions labelled under both versions by the same model whose label class differs."""
    mine, theirs = aliased(Label), aliased(Label)
    pair = [
        mine.prompt_version_id == version_id,
        theirs.prompt_version_id == against_id,
        theirs.caption_id == mine.caption_id,
        theirs.model == mine.model,
        label_class(mine.value) != label_class(theirs.value),
    ]
    if model is not None:
        pair.append(same_model(mine.model, model))
    stmt = select(Caption).where(exists().where(mine.caption_id == Caption.id, *pair))
    captions, next_cursor = _page(session, stmt, page)

    changes: dict[int, list[LabelChange]] = {}
    if captions:
        rows = session.execute(
            select(mine, theirs)
            .where(mine.caption_id.in_([c.id for c in captions]), *pair)
            .order_by(mine.caption_id, mine.model)
        )
        for label, against in rows:
            changes.setdefault(label.caption_id, []).append(
                LabelChange(
                    model=label.model,
                    label=LabelOut.model_validate(label),
                    against_label=LabelOut.model_validate(against),
                )
            )
    return ChangedLabelsPage(
        items=[
            ChangedCaption(id=c.id, text=c.text, seen=c.seen, changes=changes.get(c.id, []))
            for c in captions
        ],
        next_cursor=next_cursor,
    )


def _search_page(
    session: Session, stmt: Select[Caption], page: Page, q: str
) -> tuple[Sequence[Caption], str | None]:
    name = dialect.name(session)
    stmt = stmt.where(dialect.contains(name, Caption.text, q))
    if len(q) < MIN_INDEXED_CHARS or _near(session, name, page, q):
        return _page(session, stmt, page)
    cap = dialect.candidate_cap(name, CANDIDATE_CAP)
    ids = session.scalars(dialect.text_index_matches(name, q, cap + 1)).all()
    if len(ids) > cap:
        # Common but not near the cursor: clustered in text order, or thinned out by filters.
        return _page(session, stmt, page)
    return _page(session, stmt.where(dialect.id_in(name, Caption.id, ids)), page)


def _near(session: Session, name: str, page: Page, q: str) -> bool:
    """Whether walking the sort index from the cursor soon finds a page of captions containing
    ``q``: the next ``DENSE_WINDOW`` captions in sort order hold at least a ``1 / WALK_REACH``
    share of one. Then the walk costs less than asking the text index. Both sort indexes hold
    the text, so this reads index entries only."""
    order, after = _order_and_after(page)
    window = select(Caption.text).where(*after).order_by(*order).limit(DENSE_WINDOW).subquery()
    found = session.scalar(
        select(func.count()).where(dialect.contains(name, window.c.text, q)).select_from(window)
    )
    if not found:
        return False
    return found * WALK_REACH > page.limit


def _label_scope(prompt_version_id: int | None, model: str | None) -> list[ColumnElement[bool]]:
    """The labels that ``label`` and ``parse_status`` look at, and that a page shows."""
    scope = []
    if prompt_version_id is not None:
        scope.append(Label.prompt_version_id == prompt_version_id)
    if model is not None:
        scope.append(same_model(Label.model, model))
    return scope


def same_model(column: SQLColumnExpression[str], model: str) -> ColumnElement[bool]:
    """The model filter ignores case: a user types smollm2-135m-instruct for SmolLM2-135M-Instruct
    (a label filter probes a caption's few label rows, so lower() costs no index; PostgreSQL has
    statistics on the expression, migration 0011, to know how selective it is)."""
    return func.lower(column) == model.lower()


def _seen_or_labelled_by(run_id: int) -> ColumnElement[bool]:
    # A label is stored once per (caption, version, model), by the first run that asked: a later
    # run that saw the caption has only its caption_stats row.
    return or_(
        exists().where(CaptionStat.run_id == run_id, CaptionStat.caption_id == Caption.id),
        exists().where(Label.caption_id == Caption.id, Label.run_id == run_id),
    )


def _label_filter(
    wanted: str, scope: list[ColumnElement[bool]], prompt_version_id: int | None
) -> ColumnElement[bool]:
    """The newest override of a (caption, version) replaces every model's label of that pair
    (as it does in the trainers' tables); where there is none, the LLM labels count."""
    override = aliased(LabelOverride)
    of_caption = Label.caption_id == Caption.id
    overrides = [override.caption_id == Caption.id]
    if prompt_version_id is not None:
        overrides.append(override.prompt_version_id == prompt_version_id)
    not_overridden = ~exists().where(
        override.caption_id == Label.caption_id,
        override.prompt_version_id == Label.prompt_version_id,
    )
    if wanted == "unlabelled":
        # Unscoped, the caption's own flag (kept by ingest), which its partial indexes serve.
        no_label = (
            ~exists().where(of_caption, *scope, Label.parse_status == "ok")
            if scope
            else not_(Caption.labelled)
        )
        return and_(no_label, ~exists().where(*overrides))
    newer = aliased(LabelOverride)
    newest = ~exists().where(
        newer.caption_id == override.caption_id,
        newer.prompt_version_id == override.prompt_version_id,
        newer.id > override.id,
    )
    helpful = wanted == "helpful"
    by_override = override.value >= HELPFUL if helpful else override.value < HELPFUL
    by_llm = Label.value >= HELPFUL if helpful else Label.value < HELPFUL
    return or_(
        exists().where(*overrides, newest, by_override),
        exists().where(of_caption, *scope, by_llm, not_overridden),
    )


def _order_and_after(
    page: Page,
) -> tuple[tuple[SQLColumnExpression[Any], SQLColumnExpression[Any]], list[ColumnElement[bool]]]:
    """The sort order of ``page`` and the condition for rows after its cursor."""
    sort: CaptionSort = page.sort
    key = Caption.seen if sort == "seen" else Caption.text
    # Most seen first; the id breaks ties in the same direction so one index scan serves both.
    order = (key.desc(), Caption.id.desc()) if sort == "seen" else (key, Caption.id)
    if page.cursor is None:
        return order, []
    position, start = tuple_(key, Caption.id), tuple_(*decode_cursor(page.cursor, sort))
    return order, [position < start if sort == "seen" else position > start]


def _page(
    session: Session, stmt: Select[Caption], page: Page
) -> tuple[Sequence[Caption], str | None]:
    """Keyset pagination on (sort key, id): each page starts where the index scan left off."""
    order, after = _order_and_after(page)
    # The ids first, the rows after: the walk then needs only the sort index's entries (an
    # index-only scan on PostgreSQL, where an index scan would visit the heap for every row).
    ids = session.scalars(
        stmt.with_only_columns(Caption.id).where(*after).order_by(*order).limit(page.limit + 1)
    ).all()
    found = {c.id: c for c in session.scalars(select(Caption).where(Caption.id.in_(ids)))}
    # A caption deleted between the two statements (PostgreSQL, read committed) is left out.
    rows = [found[i] for i in ids[: page.limit] if i in found]
    if len(ids) <= page.limit or not rows:
        return rows, None
    last = rows[-1]
    return rows, encode_cursor(page.sort, getattr(last, page.sort), last.id)


def _labels_of(
    session: Session, caption_ids: list[int], scope: list[ColumnElement[bool]]
) -> dict[int, list[Label]]:
    if not caption_ids:
        return {}
    labels: dict[int, list[Label]] = {}
    for label in session.scalars(
        select(Label)
        .where(Label.caption_id.in_(caption_ids), *scope)
        .order_by(Label.caption_id, Label.prompt_version_id, Label.model)
    ):
        labels.setdefault(label.caption_id, []).append(label)
    return labels


def _newest_overrides(
    session: Session, caption_ids: list[int], prompt_version_id: int | None
) -> dict[int, LabelOverride]:
    if not caption_ids:
        return {}
    stmt = select(LabelOverride).where(LabelOverride.caption_id.in_(caption_ids))
    if prompt_version_id is not None:
        stmt = stmt.where(LabelOverride.prompt_version_id == prompt_version_id)
    newest: dict[int, LabelOverride] = {}
    for override in session.scalars(stmt.order_by(LabelOverride.id.desc())):
        newest.setdefault(override.caption_id, override)
    return newest


def _caption_out(
    caption: Caption, labels: list[Label], override: LabelOverride | None
) -> CaptionOut:
    return CaptionOut(
        id=caption.id,
        text=caption.text,
        seen=caption.seen,
        labels=[LabelOut.model_validate(label) for label in labels],
        override=OverrideOut.model_validate(override) if override is not None else None,
    )
