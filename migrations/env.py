"""Alembic environment: the URL comes from the caller's config (see backend/db/migrate.py)."""

from alembic import context

from backend.db.migrate import comparison_filter
from backend.db.models import Base
from backend.db.session import make_engine

config = context.config
target_metadata = Base.metadata


def run_migrations_online() -> None:
    engine = make_engine(config.get_main_option("sqlalchemy.url"))
    try:
        with engine.connect() as connection:
            context.configure(
                connection=connection,
                target_metadata=target_metadata,
                # SQLite cannot ALTER most constraints in place; batch mode rebuilds the table.
                render_as_batch=connection.dialect.name == "sqlite",
                include_object=comparison_filter(connection.dialect.name),
            )
            with context.begin_transaction():
                context.run_migrations()
    finally:
        engine.dispose()


if context.is_offline_mode():
    raise SystemExit("offline (--sql) migrations are not supported; run `oni db upgrade`")
run_migrations_online()
