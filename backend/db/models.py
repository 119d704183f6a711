"""The SQL schema. Alembic migrations in ``migrations/`` must match this file."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any, ClassVar

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Table,
    Text,
    UniqueConstraint,
    event,
    false,
    not_,
)
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from oni_core.templates import PROMPT_KINDS


def utcnow() -> datetime:
    return datetime.now(UTC)


class Base(DeclarativeBase):
    if TYPE_CHECKING:
        # DeclarativeBase types it as any FromClause (a class may map a subquery); every model
        # here maps a Table of its own, which ingest's bulk inserts need.
        __table__: ClassVar[Table]


# The kinds of prompt and which strict parser reads their answers.
# "run": the token a trainer gets for its own run; it may only ingest into (and read) that run.
ROLES = ("admin", "automation", "run")
RUN_STATUSES = ("queued", "starting", "running", "succeeded", "failed", "cancelled")
FINAL_STATUSES = ("succeeded", "failed", "cancelled")
SCHEDULERS = ("local", "slurm")
Timestamp = DateTime(timezone=True)
# JSON the runs table sorts and filters on (tags, summaries): PostgreSQL's json is text parsed
# again on every read (a summary sort over 10k runs: 39 ms; jsonb: 15 ms).
SearchedJSON = JSON().with_variant(JSONB(), "postgresql")


def one_of(column: str, values: tuple[str, ...]) -> str:
    return f"{column} IN ({', '.join(repr(v) for v in values)})"


class Goal(Base):
    __tablename__ = "goals"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    description: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)

    prompt_versions: Mapped[list[PromptVersion]] = relationship(back_populates="goal")


class PromptVersion(Base):
    """An immutable prompt; editing creates a child row (see the ``before_update`` guard)."""

    __tablename__ = "prompt_versions"
    __table_args__ = (
        UniqueConstraint("goal_id", "kind", "version"),
        CheckConstraint(one_of("kind", tuple(PROMPT_KINDS)), name="ck_prompt_versions_kind"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    goal_id: Mapped[int] = mapped_column(ForeignKey("goals.id", ondelete="RESTRICT"))
    kind: Mapped[str] = mapped_column(String(16))
    version: Mapped[int] = mapped_column(Integer)
    system_prompt: Mapped[str] = mapped_column(Text)
    template: Mapped[str] = mapped_column(Text)
    parser: Mapped[str] = mapped_column(String(32))
    parent_id: Mapped[int | None] = mapped_column(ForeignKey("prompt_versions.id"))
    author: Mapped[str] = mapped_column(String(128))
    note: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)

    goal: Mapped[Goal] = relationship(back_populates="prompt_versions", lazy="joined")

    @property
    def goal_name(self) -> str:
        return self.goal.name


class ImmutableRowError(RuntimeError):
    pass


@event.listens_for(PromptVersion, "before_update")
def _forbid_prompt_version_update(_mapper: Any, _conn: Any, target: PromptVersion) -> None:
    # Runs pin prompt versions; changing one in place would silently change what old labels mean.
    raise ImmutableRowError(f"prompt version {target.id} is immutable; create a new version")


class PromptPromotion(Base):
    """A prompt version made what launches of its goal and kind pin when they name none; the
    newest row per (goal, kind) wins, so promoting an older version again is a rollback and the
    rows are the history (migration 0009)."""

    __tablename__ = "prompt_promotions"
    __table_args__ = (Index("ix_prompt_promotions_goal_kind", "goal_id", "kind", "id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    goal_id: Mapped[int] = mapped_column(ForeignKey("goals.id", ondelete="RESTRICT"))
    kind: Mapped[str] = mapped_column(String(16))
    prompt_version_id: Mapped[int] = mapped_column(
        ForeignKey("prompt_versions.id", ondelete="RESTRICT")
    )
    author: Mapped[str] = mapped_column(String(128))
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)


class RunGroup(Base):
    """Runs launched together from one config (a seed sweep); curves are compared per group."""

    __tablename__ = "run_groups"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(128))
    config: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    # The researcher's own words about the sweep (migration 0006), edited with PATCH.
    tags: Mapped[list[str]] = mapped_column(SearchedJSON, default=list, server_default="[]")
    note: Mapped[str] = mapped_column(Text, default="", server_default="")
    # Stamped by every edit (None until the first): the live run list sends the group's runs
    # again, since their rows show its tags (migration 0010).
    updated_at: Mapped[datetime | None] = mapped_column(Timestamp, onupdate=utcnow)

    runs: Mapped[list[Run]] = relationship(back_populates="group", order_by="Run.seed")


class Run(Base):
    __tablename__ = "runs"
    __table_args__ = (
        CheckConstraint(one_of("status", RUN_STATUSES), name="ck_runs_status"),
        CheckConstraint(one_of("scheduler", SCHEDULERS), name="ck_runs_scheduler"),
        Index("ix_runs_status", "status"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    group_id: Mapped[int | None] = mapped_column(ForeignKey("run_groups.id", ondelete="SET NULL"))
    name: Mapped[str] = mapped_column(String(128))
    task: Mapped[str] = mapped_column(String(64))
    method: Mapped[str] = mapped_column(String(64))
    seed: Mapped[int] = mapped_column(Integer, default=0)
    config: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    prompt_version_id: Mapped[int | None] = mapped_column(ForeignKey("prompt_versions.id"))
    status: Mapped[str] = mapped_column(String(16), default="queued")
    scheduler: Mapped[str] = mapped_column(String(16), default="local")
    scheduler_id: Mapped[str | None] = mapped_column(String(128))
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(Timestamp)
    finished_at: Mapped[datetime | None] = mapped_column(Timestamp)
    exit_code: Mapped[int | None] = mapped_column(Integer)
    exit_reason: Mapped[str | None] = mapped_column(Text)
    # Where the trainer writes its checkpoints, metrics.jsonl and labels.jsonl, and its log.
    run_dir: Mapped[str | None] = mapped_column(Text)
    llm_url: Mapped[str | None] = mapped_column(Text)
    llm_model: Mapped[str | None] = mapped_column(String(256))
    # Load every SQL label of this prompt version and model before training (off: the paper).
    warm_start: Mapped[bool] = mapped_column(default=False)
    # The batch script a Slurm run was submitted with, kept for the dashboard and for audits.
    script: Mapped[str | None] = mapped_column(Text)
    # Newest env step ingested: the runs list shows progress without scanning metrics.
    env_steps: Mapped[int] = mapped_column(BigInteger, default=0)
    updated_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow, onupdate=utcnow)
    tags: Mapped[list[str]] = mapped_column(SearchedJSON, default=list, server_default="[]")
    note: Mapped[str] = mapped_column(Text, default="", server_default="")
    # Hidden from the runs table until unarchived; nothing else changes.
    archived_at: Mapped[datetime | None] = mapped_column(Timestamp)
    # Per summary key (services.runs.SUMMARY_KEYS): {"last", "step" (of the last), "best"},
    # kept by ingest, so a page of the runs table (and its sort) reads no metric rows.
    summary: Mapped[dict[str, Any]] = mapped_column(SearchedJSON, default=dict, server_default="{}")

    group: Mapped[RunGroup | None] = relationship(back_populates="runs")
    prompt_version: Mapped[PromptVersion | None] = relationship(lazy="joined")


class Metric(Base):
    __tablename__ = "metrics"
    __table_args__ = (Index("ix_metrics_run_key_step", "run_id", "key", "env_step"),)

    id: Mapped[int] = mapped_column(BigInteger().with_variant(Integer, "sqlite"), primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    key: Mapped[str] = mapped_column(String(128))
    env_step: Mapped[int] = mapped_column(BigInteger)
    wall_time: Mapped[float] = mapped_column(Float)
    value: Mapped[float] = mapped_column(Float)


class MetricRollup(Base):
    """Pre-aggregated blocks of a series: at ``level`` (a shift), row ``bucket`` holds the points
    with ``env_step >> level == bucket``. Count, min, max and sums merge exactly, so ingest adds a
    batch into them (ON CONFLICT DO UPDATE) and a curve over millions of points groups a few
    thousand of these rows instead of scanning its points (a budget:
    <= 200 ms over 10M, docs/architecture.md)."""

    __tablename__ = "metric_rollups"

    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True)
    key: Mapped[str] = mapped_column(String(128), primary_key=True)
    level: Mapped[int] = mapped_column(Integer, primary_key=True)
    bucket: Mapped[int] = mapped_column(BigInteger, primary_key=True)
    n: Mapped[int] = mapped_column(BigInteger)
    step_min: Mapped[int] = mapped_column(BigInteger)
    step_max: Mapped[int] = mapped_column(BigInteger)
    # A float: a sum of up to 2^62-sized steps would overflow a bigint; only its mean is used.
    step_sum: Mapped[float] = mapped_column(Float)
    value_min: Mapped[float] = mapped_column(Float)
    value_max: Mapped[float] = mapped_column(Float)
    value_sum: Mapped[float] = mapped_column(Float)
    wall_min: Mapped[float] = mapped_column(Float)
    wall_sum: Mapped[float] = mapped_column(Float)


class Caption(Base):
    __tablename__ = "captions"
    __table_args__ = (
        # Keyset pages of the caption browser, by frequency or alphabetically. Both hold the text
        # (migration 0005), so a search walking either tests LIKE on index entries instead of
        # visiting the table for every caption.
        Index("ix_captions_seen_id_text", "seen", "id", "text"),
        Index("ix_captions_text_id", "text", "id"),
        # Substring search (ILIKE '%q%') over a million captions; PostgreSQL only (pg_trgm).
        Index(
            "ix_captions_text_trgm",
            "text",
            postgresql_using="gin",
            postgresql_ops={"text": "public.gin_trgm_ops"},
        ).ddl_if(dialect="postgresql"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    text: Mapped[str] = mapped_column(Text)
    # sha256 of the text: a fixed-size unique key, since captions are up to 256 bytes of any text.
    hash: Mapped[str] = mapped_column(String(64), unique=True)
    # How often agents saw it, over all runs (the sum of caption_stats): sorting the browser by
    # frequency over a million captions must not aggregate caption_stats per request.
    seen: Mapped[int] = mapped_column(BigInteger, default=0)
    # Whether it has an ``ok`` label under any prompt version and model, kept by ingest (labels
    # are never deleted): the browser's "unlabelled" filter reads it from the indexes below.
    labelled: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())


# The browser's "unlabelled" filter in each sort order (0011): only captions without an ``ok``
# label, few once the annotator has caught up, so a page that has none is proved empty from a
# handful of entries instead of a probe of every caption's labels. Text included as in the full
# indexes, so a search walking them tests LIKE on index entries.
_UNLABELLED = not_(Caption.labelled)
Index(
    "ix_captions_unlabelled_seen",
    Caption.seen,
    Caption.id,
    Caption.text,
    sqlite_where=_UNLABELLED,
    postgresql_where=_UNLABELLED,
)
Index(
    "ix_captions_unlabelled_text",
    Caption.text,
    Caption.id,
    sqlite_where=_UNLABELLED,
    postgresql_where=_UNLABELLED,
)


class Label(Base):
    __tablename__ = "labels"
    __table_args__ = (
        UniqueConstraint("caption_id", "prompt_version_id", "model"),
        Index("ix_labels_prompt_version_model", "prompt_version_id", "model"),
        # The caption browser's run filter probes (run_id, caption_id) from the index alone (0007).
        Index("ix_labels_run_caption", "run_id", "caption_id"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    caption_id: Mapped[int] = mapped_column(ForeignKey("captions.id"))
    prompt_version_id: Mapped[int] = mapped_column(ForeignKey("prompt_versions.id"))
    model: Mapped[str] = mapped_column(String(256))
    # 1.0 helpful / 0.0 not; a soft label in [0, 1] in score mode; NULL when parsing failed.
    value: Mapped[float | None] = mapped_column(Float)
    raw_response: Mapped[str] = mapped_column(Text, default="")
    parse_status: Mapped[str] = mapped_column(String(32))
    latency_ms: Mapped[float | None] = mapped_column(Float)
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    # How it was asked (generate, score) and, for an answer without a label, why (0008).
    mode: Mapped[str | None] = mapped_column(String(16))
    failure: Mapped[str | None] = mapped_column(Text)


class PairLabel(Base):
    __tablename__ = "pair_labels"
    __table_args__ = (
        CheckConstraint("preference IN (0, 1, 2)", name="ck_pair_labels_preference"),
        Index("ix_pair_labels_run", "run_id"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    caption_a_id: Mapped[int] = mapped_column(ForeignKey("captions.id"))
    caption_b_id: Mapped[int] = mapped_column(ForeignKey("captions.id"))
    prompt_version_id: Mapped[int] = mapped_column(ForeignKey("prompt_versions.id"))
    model: Mapped[str] = mapped_column(String(256))
    # 1: caption_a preferred, 2: caption_b preferred, 0: tie; NULL when parsing failed.
    preference: Mapped[int | None] = mapped_column(Integer)
    raw_response: Mapped[str] = mapped_column(Text, default="")
    parse_status: Mapped[str] = mapped_column(String(32))
    latency_ms: Mapped[float | None] = mapped_column(Float)
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    # How it was asked (generate, score) and, for an answer without a label, why (0008).
    mode: Mapped[str | None] = mapped_column(String(16))
    failure: Mapped[str | None] = mapped_column(Text)


class LabelOverride(Base):
    """A human correction; the newest one per (caption, prompt version) wins over every LLM."""

    __tablename__ = "label_overrides"
    __table_args__ = (
        Index("ix_label_overrides_caption_version", "caption_id", "prompt_version_id"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    caption_id: Mapped[int] = mapped_column(ForeignKey("captions.id"))
    prompt_version_id: Mapped[int] = mapped_column(ForeignKey("prompt_versions.id"))
    value: Mapped[float] = mapped_column(Float)
    author: Mapped[str] = mapped_column(String(128))
    note: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)


class CaptionStat(Base):
    __tablename__ = "caption_stats"

    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True)
    caption_id: Mapped[int] = mapped_column(ForeignKey("captions.id"), primary_key=True)
    count: Mapped[int] = mapped_column(BigInteger, default=0)


class Token(Base):
    __tablename__ = "tokens"
    __table_args__ = (
        CheckConstraint(one_of("role", ROLES), name="ck_tokens_role"),
        CheckConstraint("(role = 'run') = (run_id IS NOT NULL)", name="ck_tokens_run_scope"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(128))
    # sha256 of the secret; the secret itself is shown once at creation and never stored.
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    role: Mapped[str] = mapped_column(String(16))
    # Set for (and only for) role "run": the one run this token may report into.
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    revoked_at: Mapped[datetime | None] = mapped_column(Timestamp)


class IngestBatch(Base):
    """A trainer batch already applied: replaying it (after a timeout, or from the spool) is a
    no-op. The row is written in the same transaction as the batch's rows."""

    __tablename__ = "ingest_batches"
    __table_args__ = (UniqueConstraint("run_id", "batch_id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    batch_id: Mapped[str] = mapped_column(String(128))
    rows: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)


class Event(Base):
    __tablename__ = "events"
    __table_args__ = (Index("ix_events_run_created", "run_id", "created_at"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(64))
    message: Mapped[str] = mapped_column(Text, default="")
    payload: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
