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


def test_0011_marks_the_captions_that_have_an_ok_label(database_url: str) -> None:
    migrate.upgrade(database_url, "0010")
    engine = make_engine(database_url)
    try:
        with engine.begin() as conn:
            now = "2026-12-01 00:00:00+00:00"
            conn.execute(text(f"INSERT INTO goals VALUES (1, 'g', '', '{now}')"))
            conn.execute(text(
                f"INSERT INTO prompt_versions VALUES (1, 1, 'label', 1, '', '', 'p', NULL, '', "
                f"'', '{now}')"
            ))  # fmt: skip
            for caption_id, text_ in enumerate(("ok", "failed", "both", "none"), start=1):
                conn.execute(text(
                    "INSERT INTO captions (id, text, hash, seen) VALUES (:id, :t, :h, 0)"
                ), {"id": caption_id, "t": text_, "h": text_})  # fmt: skip
            for caption_id, model, status in (
                (1, "m", "ok"), (2, "m", "parse_failure"), (3, "m", "parse_failure"),
                (3, "other", "ok"),
            ):  # fmt: skip
                conn.execute(text(
                    "INSERT INTO labels (caption_id, prompt_version_id, model, raw_response, "
                    f"parse_status, created_at) VALUES (:c, 1, :m, '', :s, '{now}')"
                ), {"c": caption_id, "m": model, "s": status})  # fmt: skip
        migrate.upgrade(database_url)
        with engine.connect() as conn:
            flags = dict(conn.execute(text("SELECT text, labelled FROM captions")).all())
    finally:
        engine.dispose()
    assert {text_: bool(flag) for text_, flag in flags.items()} == {
        "ok": True, "failed": False, "both": True, "none": False
    }  # fmt: skip
