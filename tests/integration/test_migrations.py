"""Migrations on SQLite and on the real PostgreSQL server."""

from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect, text

from backend.db import migrate
from backend.db.models import Base
from backend.db.session import make_engine

TABLES = {
    "goals",
    "prompt_versions",
    "runs",
    "metrics",
    "captions",
    "labels",
    "pair_labels",
    "label_overrides",
    "caption_stats",
    "tokens",
    "events",
    "run_groups",
    "ingest_batches",
    "metric_rollups",
    "prompt_promotions",
}
# SQLite only: the FTS5 caption index of migration 0005 and its shadow tables.
SQLITE_TABLES = TABLES | migrate.SQLITE_SEARCH_TABLES


def _tables(url: str) -> set[str]:
    engine = make_engine(url)
    try:
        return set(inspect(engine).get_table_names()) - {"alembic_version"}
    finally:
        engine.dispose()


def _expected_tables(url: str) -> set[str]:
    return SQLITE_TABLES if url.startswith("sqlite") else TABLES


def test_upgrade_downgrade_upgrade(database_url: str) -> None:
    migrate.upgrade(database_url)
    assert _tables(database_url) == _expected_tables(database_url)
    assert migrate.current_revision(database_url) is not None

    migrate.downgrade(database_url, "base")
    assert _tables(database_url) == set()
    assert migrate.current_revision(database_url) is None

    migrate.upgrade(database_url)
    assert _tables(database_url) == _expected_tables(database_url)


def test_migrations_match_models(database_url: str) -> None:
    """A model change without a migration (or the reverse) fails here."""
    migrate.upgrade(database_url)
    engine = make_engine(database_url)
    try:
        with engine.connect() as conn:
            context = MigrationContext.configure(
                conn, opts={"include_object": migrate.comparison_filter(conn.dialect.name)}
            )
            diff = compare_metadata(context, Base.metadata)
    finally:
        engine.dispose()
    assert diff == []


def test_sqlite_runs_in_wal_mode_with_foreign_keys(sqlite_url: str) -> None:
    migrate.upgrade(sqlite_url)
    engine = make_engine(sqlite_url)
    try:
        with engine.connect() as conn:
            assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
            assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
    finally:
        engine.dispose()
