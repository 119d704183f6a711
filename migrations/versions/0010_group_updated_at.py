"""seed groups record when they were last edited, so the live run list sends their runs again

Revision ID: 0010
Revises: 0009

A run's row in the runs table shows its seed group's tags. Renaming, tagging or annotating a
group changed no run row, so the run list stream (which compares each run's status, progress and
``updated_at``) never sent the edit to a dashboard already open. ``run_groups.updated_at`` is
stamped by every edit and stays NULL for a group never edited; a run's stamp in the stream is the
later of its own and its group's.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0010"
down_revision: str | None = "0009"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # ADD COLUMN, not batch_alter_table: on SQLite a batch copy of a table drops its triggers.
    op.add_column("run_groups", sa.Column("updated_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    op.drop_column("run_groups", "updated_at")
