from fastapi import APIRouter, HTTPException, status
from sqlalchemy import select

from backend.api.deps import AdminToken, SessionDep
from backend.db.models import Goal
from backend.schemas.prompts import GoalCreate, GoalOut

router = APIRouter(prefix="/goals", tags=["goals"])


@router.get("", response_model=list[GoalOut])
def list_goals(session: SessionDep) -> list[Goal]:
    return list(session.scalars(select(Goal).order_by(Goal.id)))


@router.post("", response_model=GoalOut, status_code=status.HTTP_201_CREATED)
def create_goal(body: GoalCreate, session: SessionDep, _token: AdminToken) -> Goal:
    if session.scalar(select(Goal.id).where(Goal.name == body.name)) is not None:
        raise HTTPException(status.HTTP_409_CONFLICT, f"goal {body.name!r} already exists")
    goal = Goal(name=body.name, description=body.description)
    session.add(goal)
    session.commit()
    return goal
