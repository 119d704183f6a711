"""the run table as the home of a study: tags and notes on runs and groups, archived runs, and a
per-run summary of its headline metrics

Revision ID: 0006
Revises: 0005

``runs.summary`` holds, per key of ``SUMMARY_KEYS``, the last value (at the largest env step),
that step and the best (largest) value; ingest keeps it from then on. The backfill reads the
stored points of runs older than this revision. The keys are this revision's, frozen here on
purpose; they equal ``backend.services.runs.SUMMARY_KEYS`` at this revision.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

SUMMARY_KEYS = ("reward", "success", "fps")
# jsonb on PostgreSQL: the runs table sorts and filters on these (models.SearchedJSON).
SEARCHED_JSON = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def upgrade() -> None:
    # ADD COLUMN, not batch_alter_table: on SQLite a batch copy of a table drops its triggers.
    for table in ("runs", "run_groups"):
        op.add_column(table, sa.Column("tags", SEARCHED_JSON, server_default="[]", nullable=False))
        op.add_column(table, sa.Column("note", sa.Text(), server_default="", nullable=False))
    op.add_column("runs", sa.Column("archived_at", sa.DateTime(timezone=True), nullable=True))
    op.add_column("runs", sa.Column("summary", SEARCHED_JSON, server_default="{}", nullable=False))
    _backfill_summaries()


def _backfill_summaries() -> None:
    conn = op.get_bind()
    keys = sa.bindparam("keys", expanding=True)
    best = conn.execute(
        sa.text(
            "SELECT run_id, key, max(value), max(env_step) FROM metrics WHERE key IN :keys "
            "GROUP BY run_id, key"
        ).bindparams(keys),
        {"keys": list(SUMMARY_KEYS)},
    ).all()
    summaries: dict[int, dict[str, dict[str, float]]] = {}
    for run_id, key, top, step in best:
        last = conn.execute(
            sa.text(
                "SELECT value FROM metrics WHERE run_id = :run AND key = :key AND env_step = :step "
                "ORDER BY id DESC LIMIT 1"
            ),
            {"run": run_id, "key": key, "step": step},
        ).scalar_one()
        summaries.setdefault(run_id, {})[key] = {"last": last, "step": step, "best": top}
    for run_id, summary in summaries.items():
        conn.execute(
            sa.text("UPDATE runs SET summary = :summary WHERE id = :run").bindparams(
                sa.bindparam("summary", type_=SEARCHED_JSON)
            ),
            {"summary": summary, "run": run_id},
        )


def downgrade() -> None:
    op.drop_column("runs", "summary")
    op.drop_column("runs", "archived_at")
    for table in ("run_groups", "runs"):
        op.drop_column(table, "note")
        op.drop_column(table, "tags")
