"""Runs: launch (a seed group), list, read, cancel; their events and log."""

from collections import deque
from pathlib import Path
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request, status
from sqlalchemy import func, select

from backend.api.deps import AutomationToken, SessionDep, get_run_or_404
from backend.db.models import Event, Label, Metric, Run
from backend.schemas.common import Id, Offset
from backend.schemas.runs import (
    EventOut,
    LogTail,
    RunCreate,
    RunDetail,
    RunOut,
    RunsLaunched,
    RunStatus,
)
from backend.services.groups import group_out
from backend.services.runs import cancel_run, create_runs, resume_run

router = APIRouter(prefix="/runs", tags=["runs"])

SORTS = {
    "created": Run.id,
    "status": Run.status,
    "env_steps": Run.env_steps,
    "task": Run.task,
    "method": Run.method,
}


@router.post("", response_model=RunsLaunched, status_code=status.HTTP_201_CREATED)
def launch(
    body: RunCreate, request: Request, session: SessionDep, _token: AutomationToken
) -> RunsLaunched:
    group = create_runs(session, body, request.app.state.settings)
    session.commit()
    runs = list(group.runs)
    return RunsLaunched(group=group_out(session, group), runs=run_outs(session, runs))


@router.get("", response_model=list[RunOut])
def list_runs(
    session: SessionDep,
    status_: Annotated[list[RunStatus] | None, Query(alias="status")] = None,
    group_id: Annotated[Id | None, Query()] = None,
    task: Annotated[str | None, Query(max_length=64)] = None,
    method: Annotated[str | None, Query(max_length=64)] = None,
    sort: Literal["created", "status", "env_steps", "task", "method"] = "created",
    order: Literal["asc", "desc"] = "desc",
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[Offset, Query()] = 0,
) -> list[RunOut]:
    query = select(Run)
    if status_:
        query = query.where(Run.status.in_(status_))
    if group_id is not None:
        query = query.where(Run.group_id == group_id)
    if task is not None:
        query = query.where(Run.task == task)
    if method is not None:
        query = query.where(Run.method == method)
    column = SORTS[sort]
    query = query.order_by(column.desc() if order == "desc" else column.asc(), Run.id.desc())
    return run_outs(session, list(session.scalars(query.limit(limit).offset(offset))))


@router.get("/{run_id}", response_model=RunDetail)
def get_run(run_id: Id, session: SessionDep) -> RunDetail:
    run = get_run_or_404(session, run_id)
    out = run_outs(session, [run])[0]
    return RunDetail(**out.model_dump(), script=run.script)


@router.post("/{run_id}/cancel", response_model=RunOut)
def cancel(run_id: Id, request: Request, session: SessionDep, _token: AutomationToken) -> RunOut:
    run = get_run_or_404(session, run_id)
    cancel_run(session, run, request.app.state.schedulers)
    session.commit()
    return run_outs(session, [run])[0]


@router.post("/{run_id}/resume", response_model=RunOut)
def resume(run_id: Id, session: SessionDep, _token: AutomationToken) -> RunOut:
    """Queue a failed or cancelled run again: same directory, from its last checkpoint."""
    run = get_run_or_404(session, run_id)
    resume_run(session, run)
    session.commit()
    return run_outs(session, [run])[0]


@router.get("/{run_id}/events", response_model=list[EventOut])
def events(
    run_id: Id,
    session: SessionDep,
    after: Annotated[Offset, Query(description="Only events with a larger id.")] = 0,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
) -> list[Event]:
    get_run_or_404(session, run_id)
    query = (
        select(Event)
        .where(Event.run_id == run_id, Event.id > after)
        .order_by(Event.id)
        .limit(limit)
    )
    return list(session.scalars(query))


@router.get("/{run_id}/log", response_model=LogTail)
def log_tail(
    run_id: Id, session: SessionDep, lines: Annotated[int, Query(ge=1, le=5000)] = 200
) -> LogTail:
    run = get_run_or_404(session, run_id)
    path = Path(run.run_dir) / "train.log" if run.run_dir else None
    if path is None or not path.is_file():
        return LogTail(run_id=run_id, path=None, lines=[], truncated=False)
    with path.open(errors="replace") as f:
        tail = deque(f, maxlen=lines + 1)
    truncated = len(tail) > lines
    return LogTail(
        run_id=run_id,
        path=str(path),
        lines=[line.rstrip("\n") for line in list(tail)[-lines:]],
        truncated=truncated,
    )


def run_outs(session: SessionDep, runs: list[Run]) -> list[RunOut]:
    """The page's label counts and newest FPS in one query each, not one per run."""
    ids = [run.id for run in runs]
    if not ids:
        return []
    labels = dict(
        session.execute(
            select(Label.run_id, func.count()).where(Label.run_id.in_(ids)).group_by(Label.run_id)
        ).all()
    )
    newest = (
        select(Metric.run_id, func.max(Metric.id).label("id"))
        .where(Metric.run_id.in_(ids), Metric.key == "fps")
        .group_by(Metric.run_id)
        .subquery()
    )
    fps = dict(
        session.execute(
            select(Metric.run_id, Metric.value).join(newest, Metric.id == newest.c.id)
        ).all()
    )
    return [
        RunOut.model_validate(run).model_copy(
            update={"labels": labels.get(run.id, 0), "fps": fps.get(run.id)}
        )
        for run in runs
    ]
