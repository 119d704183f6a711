"""caption browser: each caption says whether it has an ok label, and the captions without one are
indexed in both sort orders

Revision ID: 0011
Revises: 0010

``GET /api/captions?label=unlabelled`` kept a caption with no ``ok`` label and no override. When
there are none (the annotator has caught up), no plan could stop early: PostgreSQL hashed all
970k ``ok`` labels into an anti join, SQLite probed the labels of each of the 170k captions (at 1M
labels: 438 ms on SQLite, the slowest of the bench's 64 queries). ``captions.labelled`` is set by
ingest when a caption's first ``ok`` label arrives (labels are never deleted), and two partial
indexes hold only the captions where it is false, so such a page reads a handful of entries.
The filter with a prompt version or a model still probes the labels of that scope. The backfill
rewrites every labelled caption's row once; on PostgreSQL autovacuum then reclaims the old rows
(until it has, the trigram index's pending entries slowed a rare-term search 10x in the bench).

On PostgreSQL, statistics on ``lower(model)``: every model filter is case-insensitive
(``services/captions.same_model``), and without statistics on the expression the planner takes
0.5% for its selectivity. ``model=smollm2-135m&parse_status=parse_failure`` (16k of 1M labels
estimated at 167) then ran as a sequential scan of all labels hashed into a semi join (307 ms)
instead of a walk of the seen index probing each caption's labels (9 ms). Expression statistics
need PostgreSQL 14.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0011"
down_revision: str | None = "0010"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

INDEXES = {
    "ix_captions_unlabelled_seen": ["seen", "id", "text"],
    "ix_captions_unlabelled_text": ["text", "id"],
}


def upgrade() -> None:
    # ADD COLUMN, not batch_alter_table: on SQLite a batch copy of a table drops its triggers.
    op.add_column(
        "captions",
        sa.Column("labelled", sa.Boolean(), nullable=False, server_default=sa.false()),
    )
    captions = sa.table("captions", sa.column("id"), sa.column("labelled", sa.Boolean()))
    labels = sa.table("labels", sa.column("caption_id"), sa.column("parse_status"))
    op.execute(
        captions.update()
        .where(
            sa.exists().where(labels.c.caption_id == captions.c.id, labels.c.parse_status == "ok")
        )
        .values(labelled=sa.true())
    )
    if op.get_bind().dialect.name == "postgresql":
        op.execute("CREATE STATISTICS labels_lower_model ON (lower(model)) FROM labels")
        op.execute("ANALYZE labels")
    unlabelled = sa.not_(sa.column("labelled", sa.Boolean()))
    for name, columns in INDEXES.items():
        op.create_index(
            name, "captions", columns, sqlite_where=unlabelled, postgresql_where=unlabelled
        )


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute("DROP STATISTICS labels_lower_model")
    for name in INDEXES:
        op.drop_index(name, "captions")
    op.drop_column("captions", "labelled")
