"""caption browser: the run filter's label probe from one index entry, (run_id, caption_id)

Revision ID: 0007
Revises: 0006

``GET /api/captions?run_id=`` keeps a caption if the run saw it (caption_stats, keyed by
(run_id, caption_id)) or labelled it. The labels half probed ``labels`` per caption by caption_id
and read each label row for its run_id (SQLite), or built a hash of the run's labels from a
bitmap heap scan over a third of the table (PostgreSQL: 50k labels, 16k heap pages, ~0.5 s at 1M
labels). (run_id, caption_id) answers both from the index alone and still serves what the
run_id index did (the run's labels; ON DELETE SET NULL of a run).
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_index("ix_labels_run_caption", "labels", ["run_id", "caption_id"])
    op.drop_index("ix_labels_run", "labels")


def downgrade() -> None:
    op.create_index("ix_labels_run", "labels", ["run_id"])
    op.drop_index("ix_labels_run_caption", "labels")
