"""metric rollups: per-series blocks of fixed env-step widths, written by ingest, read by curves

Revision ID: 0004
Revises: 0003

The backfill gives runs stored before this revision their rollups: the finest level from the raw
points, each coarser level from the level below it (4x fewer rows per step). Its levels are this
revision's, frozen here on purpose (a migration must not change when the service code does); they
equal the service's ``LEVELS`` (``backend.services.rollups``) as of this revision.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

LEVELS = (10, 12, 14, 16, 18, 20, 22, 24)
COLUMNS = (
    "run_id, key, level, bucket, n, step_min, step_max, step_sum, value_min, value_max, "
    "value_sum, wall_min, wall_sum"
)


def upgrade() -> None:
    op.create_table(
        "metric_rollups",
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("key", sa.String(length=128), nullable=False),
        sa.Column("level", sa.Integer(), nullable=False),
        sa.Column("bucket", sa.BigInteger(), nullable=False),
        sa.Column("n", sa.BigInteger(), nullable=False),
        sa.Column("step_min", sa.BigInteger(), nullable=False),
        sa.Column("step_max", sa.BigInteger(), nullable=False),
        sa.Column("step_sum", sa.Float(), nullable=False),
        sa.Column("value_min", sa.Float(), nullable=False),
        sa.Column("value_max", sa.Float(), nullable=False),
        sa.Column("value_sum", sa.Float(), nullable=False),
        sa.Column("wall_min", sa.Float(), nullable=False),
        sa.Column("wall_sum", sa.Float(), nullable=False),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("run_id", "key", "level", "bucket"),
    )
    # Literal widths, not bound parameters: PostgreSQL matches a GROUP BY expression to the
    # selected one only when they are the same text.
    first = LEVELS[0]
    op.execute(
        f"INSERT INTO metric_rollups ({COLUMNS}) "
        f"SELECT run_id, key, {first}, env_step / {1 << first}, count(*), min(env_step), "
        "max(env_step), sum(CAST(env_step AS FLOAT)), min(value), max(value), sum(value), "
        f"min(wall_time), sum(wall_time) FROM metrics GROUP BY run_id, key, env_step / {1 << first}"
    )
    for finer, level in zip(LEVELS, LEVELS[1:], strict=False):
        ratio = 1 << (level - finer)
        op.execute(
            f"INSERT INTO metric_rollups ({COLUMNS}) "
            f"SELECT run_id, key, {level}, bucket / {ratio}, sum(n), min(step_min), "
            "max(step_max), sum(step_sum), min(value_min), max(value_max), sum(value_sum), "
            f"min(wall_min), sum(wall_sum) FROM metric_rollups WHERE level = {finer} "
            f"GROUP BY run_id, key, bucket / {ratio}"
        )


def downgrade() -> None:
    op.drop_table("metric_rollups")
