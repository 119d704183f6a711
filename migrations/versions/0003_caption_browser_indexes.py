"""caption browser indexes: keyset order by (seen, id) and (text, id); trigram search on PostgreSQL

Revision ID: 0003
Revises: 0002

pg_trgm ships with PostgreSQL (contrib) but creating an extension needs a role allowed to; it is
created in ``public`` because extensions are per database while ONI's schema may be any.
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("captions") as batch:
        batch.drop_index("ix_captions_seen")
        batch.create_index("ix_captions_seen_id", ["seen", "id"])
        batch.create_index("ix_captions_text_id", ["text", "id"])
    if op.get_bind().dialect.name == "postgresql":
        op.execute("CREATE EXTENSION IF NOT EXISTS pg_trgm SCHEMA public")
        op.execute(
            "CREATE INDEX ix_captions_text_trgm ON captions USING gin (text public.gin_trgm_ops)"
        )


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute("DROP INDEX ix_captions_text_trgm")
    with op.batch_alter_table("captions") as batch:
        batch.drop_index("ix_captions_text_id")
        batch.drop_index("ix_captions_seen_id")
        batch.create_index("ix_captions_seen", ["seen"])
