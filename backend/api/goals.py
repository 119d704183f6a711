from fastapi import APIRouter, HTTPException, status

from backend.api.deps import AdminToken, SessionDep
from backend.db.models import Goal
from backend.schemas.prompts import GoalCreate, GoalOut
from backend.services import goals

router = APIRouter(prefix="/goals", tags=["goals"])


@router.get("", response_model=list[GoalOut])
def list_goals(session: SessionDep) -> list[Goal]:
    return goals.list_goals(session)


@router.post("", response_model=GoalOut, status_code=status.HTTP_201_CREATED)
def create_goal(body: GoalCreate, session: SessionDep, _token: AdminToken) -> Goal:
    try:
        goal = goals.create_goal(session, body.name, body.description)
    except goals.GoalExists as err:
        raise HTTPException(status.HTTP_409_CONFLICT, str(err)) from None
    session.commit()
    return goal
