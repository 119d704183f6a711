"""runs scheduling, seed groups, run-scoped tokens, idempotent ingest, caption frequency

Revision ID: 0002
Revises: 0001
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

OLD_STATUSES = "status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')"
NEW_STATUSES = "status IN ('queued', 'starting', 'running', 'succeeded', 'failed', 'cancelled')"


def upgrade() -> None:
    op.create_table(
        "run_groups",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=128), nullable=False),
        sa.Column("config", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("runs") as batch:
        batch.add_column(sa.Column("group_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("run_dir", sa.Text(), nullable=True))
        batch.add_column(sa.Column("llm_url", sa.Text(), nullable=True))
        batch.add_column(sa.Column("llm_model", sa.String(length=256), nullable=True))
        batch.add_column(
            sa.Column("warm_start", sa.Boolean(), nullable=False, server_default=sa.false())
        )
        batch.add_column(sa.Column("script", sa.Text(), nullable=True))
        batch.add_column(
            sa.Column("env_steps", sa.BigInteger(), nullable=False, server_default="0")
        )
        batch.add_column(
            sa.Column(
                "updated_at",
                sa.DateTime(timezone=True),
                nullable=False,
                server_default=sa.func.current_timestamp(),
            )
        )
        batch.create_foreign_key(
            "fk_runs_group_id", "run_groups", ["group_id"], ["id"], ondelete="SET NULL"
        )
        batch.drop_constraint("ck_runs_status", type_="check")
        batch.create_check_constraint("ck_runs_status", NEW_STATUSES)
        batch.create_check_constraint("ck_runs_scheduler", "scheduler IN ('local', 'slurm')")
        batch.create_index("ix_runs_status", ["status"])

    with op.batch_alter_table("tokens") as batch:
        batch.add_column(sa.Column("run_id", sa.Integer(), nullable=True))
        batch.create_foreign_key("fk_tokens_run_id", "runs", ["run_id"], ["id"], ondelete="CASCADE")
        batch.drop_constraint("ck_tokens_role", type_="check")
        batch.create_check_constraint("ck_tokens_role", "role IN ('admin', 'automation', 'run')")
        batch.create_check_constraint(
            "ck_tokens_run_scope", "(role = 'run') = (run_id IS NOT NULL)"
        )

    with op.batch_alter_table("captions") as batch:
        batch.add_column(sa.Column("seen", sa.BigInteger(), nullable=False, server_default="0"))
        batch.create_index("ix_captions_seen", ["seen"])

    op.create_index("ix_labels_prompt_version_model", "labels", ["prompt_version_id", "model"])
    op.create_index("ix_labels_run", "labels", ["run_id"])
    op.create_index("ix_pair_labels_run", "pair_labels", ["run_id"])
    op.create_index(
        "ix_label_overrides_caption_version", "label_overrides", ["caption_id", "prompt_version_id"]
    )
    op.create_table(
        "ingest_batches",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("batch_id", sa.String(length=128), nullable=False),
        sa.Column("rows", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("run_id", "batch_id"),
    )


def downgrade() -> None:
    op.drop_table("ingest_batches")
    op.drop_index("ix_label_overrides_caption_version", table_name="label_overrides")
    op.drop_index("ix_pair_labels_run", table_name="pair_labels")
    op.drop_index("ix_labels_run", table_name="labels")
    op.drop_index("ix_labels_prompt_version_model", table_name="labels")
    with op.batch_alter_table("captions") as batch:
        batch.drop_index("ix_captions_seen")
        batch.drop_column("seen")
    op.execute("DELETE FROM tokens WHERE role = 'run'")
    with op.batch_alter_table("tokens") as batch:
        batch.drop_constraint("ck_tokens_run_scope", type_="check")
        batch.drop_constraint("ck_tokens_role", type_="check")
        batch.create_check_constraint("ck_tokens_role", "role IN ('admin', 'automation')")
        batch.drop_constraint("fk_tokens_run_id", type_="foreignkey")
        batch.drop_column("run_id")
    op.execute("UPDATE runs SET status = 'queued' WHERE status = 'starting'")
    with op.batch_alter_table("runs") as batch:
        batch.drop_index("ix_runs_status")
        batch.drop_constraint("ck_runs_scheduler", type_="check")
        batch.drop_constraint("ck_runs_status", type_="check")
        batch.create_check_constraint("ck_runs_status", OLD_STATUSES)
        batch.drop_constraint("fk_runs_group_id", type_="foreignkey")
        for column in (
            "updated_at", "env_steps", "script", "warm_start", "llm_model", "llm_url", "run_dir",
            "group_id",
        ):  # fmt: skip
            batch.drop_column(column)
    op.drop_table("run_groups")
