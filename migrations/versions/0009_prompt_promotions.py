"""prompt versions become the default of launches only when promoted: an append-only history

Revision ID: 0009
Revises: 0008

Until now a launch that named no prompt version pinned the goal's newest of the kind it needs,
so saving a draft silently changed every later launch, scripts included. A promotion row marks a
version as what launches use (the newest promotion of a goal and kind wins); promoting an older
version again is a rollback, and the rows are the history. Versions stay immutable.

Backfill: the newest version of each goal and kind is promoted, so existing deployments launch
what they launched before.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0009"
down_revision: str | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "prompt_promotions",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("goal_id", sa.Integer(), sa.ForeignKey("goals.id", ondelete="RESTRICT"),
                  nullable=False),
        sa.Column("kind", sa.String(16), nullable=False),
        sa.Column("prompt_version_id", sa.Integer(),
                  sa.ForeignKey("prompt_versions.id", ondelete="RESTRICT"), nullable=False),
        sa.Column("author", sa.String(128), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )  # fmt: skip
    op.create_index(
        "ix_prompt_promotions_goal_kind", "prompt_promotions", ["goal_id", "kind", "id"]
    )
    op.execute(
        """
        INSERT INTO prompt_promotions (goal_id, kind, prompt_version_id, author, created_at)
        SELECT v.goal_id, v.kind, v.id, 'migration 0009', v.created_at
        FROM prompt_versions v
        WHERE v.version = (SELECT MAX(w.version) FROM prompt_versions w
                           WHERE w.goal_id = v.goal_id AND w.kind = v.kind)
        ORDER BY v.id
        """
    )


def downgrade() -> None:
    op.drop_index("ix_prompt_promotions_goal_kind", "prompt_promotions")
    op.drop_table("prompt_promotions")
