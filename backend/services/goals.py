"""Goals: the names prompt versions are written for."""

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Goal


class GoalExists(ValueError):
    pass


def list_goals(session: Session) -> list[Goal]:
    return list(session.scalars(select(Goal).order_by(Goal.id)))


def create_goal(session: Session, name: str, description: str) -> Goal:
    """A new goal (flushed, not committed); GoalExists when the name is taken."""
    if session.scalar(select(Goal.id).where(Goal.name == name)) is not None:
        raise GoalExists(f"goal {name!r} already exists")
    goal = Goal(name=name, description=description)
    session.add(goal)
    session.flush()
    return goal
