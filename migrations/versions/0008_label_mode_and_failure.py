"""labels and pair labels keep the annotation mode and, for an answer that gave no label, why

Revision ID: 0008
Revises: 0007

The annotator writes both into labels.jsonl (``mode``: generate or score; ``failure``: why an
answer gave no label, or why the server refused it). SQL kept neither, so the caption browser
could not say why a label is missing, nor tell score-mode probabilities from generated labels.
Rows stored before this revision have neither (NULL).
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TABLES = ("labels", "pair_labels")


def upgrade() -> None:
    for table in TABLES:
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("mode", sa.String(16), nullable=True))
            batch.add_column(sa.Column("failure", sa.Text(), nullable=True))


def downgrade() -> None:
    for table in TABLES:
        with op.batch_alter_table(table) as batch:
            batch.drop_column("failure")
            batch.drop_column("mode")
