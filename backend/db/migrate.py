"""Apply Alembic migrations programmatically (backend start-up and ``oni db upgrade``)."""

from collections.abc import Callable
from typing import Any

from alembic import command
from alembic.config import Config

from backend.settings import REPO_ROOT


def alembic_config(database_url: str) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(REPO_ROOT / "migrations"))
    # Alembic's ini interpolation would treat '%' in passwords or options as syntax.
    cfg.set_main_option("sqlalchemy.url", database_url.replace("%", "%%"))
    return cfg


def upgrade(database_url: str, revision: str = "head") -> None:
    command.upgrade(alembic_config(database_url), revision)


def downgrade(database_url: str, revision: str) -> None:
    command.downgrade(alembic_config(database_url), revision)


def current_revision(database_url: str) -> str | None:
    from alembic.runtime.migration import MigrationContext

    from backend.db.session import make_engine

    engine = make_engine(database_url)
    try:
        with engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()
    finally:
        engine.dispose()


# SQLite's FTS5 caption index (migration 0005) and its shadow tables: no model describes them.
SQLITE_SEARCH_TABLES = frozenset(
    f"caption_search{suffix}" for suffix in ("", "_data", "_idx", "_docsize", "_config")
)


def comparison_filter(dialect: str) -> Callable[..., bool]:
    """Alembic's ``include_object`` for ``dialect``: autogenerate ignores ``ddl_if(dialect=...)``,
    so without this a PostgreSQL-only index would look missing on SQLite, and it knows nothing
    of virtual tables, so SQLite's FTS5 index would look like a table to drop."""

    def include(obj: Any, name: str | None, type_: str, reflected: bool, _other: Any) -> bool:
        if type_ == "table" and reflected and dialect == "sqlite":
            return name not in SQLITE_SEARCH_TABLES
        condition = getattr(obj, "_ddl_if", None) if type_ == "index" else None
        return condition is None or condition.dialect in (None, dialect)

    return include
