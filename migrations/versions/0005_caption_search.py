"""caption search: the text in the seen-order index; on SQLite an FTS5 trigram index over
captions.text kept in sync by triggers

Revision ID: 0005
Revises: 0004

SQLite has no index that serves ``LIKE '%q%'``, so a rare substring walked every caption. The
FTS5 table is external-content (``content='captions'``): it stores only the trigram index, the
text stays in ``captions``. The triggers keep it in sync with every write, so ingest's bulk
INSERT and its ``seen`` upserts need no change (an UPDATE that leaves the text alone does not
touch the index). PostgreSQL already has the pg_trgm GIN index of 0003.

(seen, id, text) replaces (seen, id): a search for a common term walks captions in seen order and
tests LIKE on each; from the index entry that is 7x faster than a table lookup per caption on
SQLite (1M captions: 1.7 s -> 0.3 s for a full walk), and an index-only scan on PostgreSQL.

A later ``batch_alter_table("captions")`` on SQLite recreates the table and drops these triggers:
such a migration must create them again (``create_sync_triggers`` below shows the statements).
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TRIGGERS = {
    "captions_search_insert": """
        AFTER INSERT ON captions BEGIN
            INSERT INTO caption_search (rowid, text) VALUES (new.id, new.text);
        END""",
    "captions_search_delete": """
        AFTER DELETE ON captions BEGIN
            INSERT INTO caption_search (caption_search, rowid, text)
            VALUES ('delete', old.id, old.text);
        END""",
    "captions_search_update": """
        AFTER UPDATE OF text ON captions BEGIN
            INSERT INTO caption_search (caption_search, rowid, text)
            VALUES ('delete', old.id, old.text);
            INSERT INTO caption_search (rowid, text) VALUES (new.id, new.text);
        END""",
}


def create_sync_triggers() -> None:
    for name, body in TRIGGERS.items():
        op.execute(f"CREATE TRIGGER {name} {body}")


def upgrade() -> None:
    op.create_index("ix_captions_seen_id_text", "captions", ["seen", "id", "text"])
    op.drop_index("ix_captions_seen_id", "captions")
    if op.get_bind().dialect.name != "sqlite":
        return
    # case_sensitive 0 folds case like the search's case-insensitive LIKE (and more: it folds
    # non-ASCII letters too, so its matches are a superset and LIKE stays the exact check).
    op.execute(
        "CREATE VIRTUAL TABLE caption_search USING fts5(text, content='captions', "
        "content_rowid='id', tokenize='trigram case_sensitive 0')"
    )
    create_sync_triggers()
    op.execute("INSERT INTO caption_search (caption_search) VALUES ('rebuild')")


def downgrade() -> None:
    if op.get_bind().dialect.name == "sqlite":
        for name in TRIGGERS:
            op.execute(f"DROP TRIGGER {name}")
        op.execute("DROP TABLE caption_search")
    op.create_index("ix_captions_seen_id", "captions", ["seen", "id"])
    op.drop_index("ix_captions_seen_id_text", "captions")
