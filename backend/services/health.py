"""The database check behind ``GET /api/health``: apart so that the router builds no SQL."""

from sqlalchemy import text
from sqlalchemy.orm import Session


def check_database(session: Session) -> None:
    """A round trip to the database; raises when it does not answer."""
    session.execute(text("SELECT 1"))
