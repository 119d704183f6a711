"""Engine and session factory; the FastAPI dependency that hands a session to a request."""

from collections.abc import Iterator
from pathlib import Path
from typing import Any, cast

from sqlalchemy import CursorResult, Engine, Result, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

SQLITE_CACHE_KIB = 64 * 1024  # per connection, grown only as pages are used


def make_engine(url: str) -> Engine:
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        return create_engine(url, pool_pre_ping=True)

    if parsed.database and parsed.database != ":memory:":
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(url, connect_args={"check_same_thread": False})

    @event.listens_for(engine, "connect")
    def _sqlite_pragmas(dbapi_conn: Any, _record: Any) -> None:
        cursor = dbapi_conn.cursor()
        # WAL lets the dashboard read while ingest writes; SQLite leaves FKs off unless asked.
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA busy_timeout=5000")
        # Safe in WAL mode: a commit no longer waits for an fsync of the WAL (only checkpoints
        # do), and the database stays consistent whatever happens; a process crash loses
        # nothing, only a power cut or OS crash can lose the last commits. That fsync was a
        # fifth to a quarter of an ingest request (the ingest budget: >= 10k rows/s).
        cursor.execute("PRAGMA synchronous=NORMAL")
        # A million captions' indexes are far past the default 2 MiB page cache: each ingest
        # batch inserts into random pages of the caption hash index.
        cursor.execute(f"PRAGMA cache_size=-{SQLITE_CACHE_KIB}")
        cursor.close()

    return engine


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(bind=engine, expire_on_commit=False)


def session_scope(factory: sessionmaker[Session]) -> Iterator[Session]:
    """One session per unit of work: committed by the caller, rolled back on any error."""
    session = factory()
    try:
        yield session
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


def rowcount(result: Result[Any]) -> int:
    """The rows an INSERT, UPDATE or DELETE matched. ``Session.execute`` is typed to return a
    plain Result, which has no rowcount, though for these statements it is a CursorResult."""
    return cast(CursorResult[Any], result).rowcount
