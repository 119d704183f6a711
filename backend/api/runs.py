"""Runs: launch (a seed group), search and page, read, edit, archive, delete, cancel, resume;
their events and log."""

from pathlib import Path
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Response, status

from backend.api.deps import (
    AdminToken,
    AutomationToken,
    SchedulersDep,
    SessionDep,
    SettingsDep,
    get_run_or_404,
)
from backend.db.models import Event
from backend.schemas.common import Id, Offset
from backend.schemas.runs import (
    EventOut,
    LogTail,
    RunCreate,
    RunDeleted,
    RunDetail,
    RunListQuery,
    RunOut,
    RunPage,
    RunPatch,
    RunsLaunched,
)
from backend.services.groups import group_out
from backend.services.run_log import tail
from backend.services.run_search import list_runs as search_runs
from backend.services.run_views import run_events, run_outs
from backend.services.runs import (
    add_event,
    cancel_run,
    check_llm_for_launch,
    check_sf_args,
    create_runs,
    delete_run,
    delete_run_files,
    edit_run,
    resume_run,
)
from oni_core.run_layout import LOG_FILE

router = APIRouter(prefix="/runs", tags=["runs"])


@router.post("", response_model=RunsLaunched, status_code=status.HTTP_201_CREATED)
def launch(
    body: RunCreate, session: SessionDep, settings: SettingsDep, _token: AutomationToken
) -> RunsLaunched:
    check_sf_args(body)  # before any row: a refusal changes nothing
    llm = check_llm_for_launch(body, settings)
    group = create_runs(session, body, settings, llm.engine if llm is not None else None)
    if llm is not None and llm.state != "ok":
        for run in group.runs:
            add_event(session, run, f"llm_{llm.state}", f"model not checked at launch: "
                      f"{llm.detail}; the run waits for the server")  # fmt: skip
    session.commit()
    runs = list(group.runs)
    return RunsLaunched(group=group_out(session, group), runs=run_outs(session, runs))


@router.get("", response_model=RunPage)
def list_runs(query: Annotated[RunListQuery, Query()], session: SessionDep) -> Response:
    runs, next_cursor = search_runs(session, query)
    page = RunPage(items=run_outs(session, runs), next_cursor=next_cursor)
    # Already a validated RunPage: FastAPI's response_model would dump, validate and encode it
    # again, which was a third of a 100-run page.
    return Response(page.model_dump_json(), media_type="application/json")


@router.get("/{run_id}", response_model=RunDetail)
def get_run(run_id: Id, session: SessionDep) -> RunDetail:
    run = get_run_or_404(session, run_id)
    out = run_outs(session, [run])[0]
    return RunDetail(**out.model_dump(), script=run.script)


@router.patch("/{run_id}", response_model=RunOut)
def patch_run(run_id: Id, body: RunPatch, session: SessionDep, _token: AutomationToken) -> RunOut:
    """Rename, tag, annotate, archive or unarchive; the fields left out keep their value."""
    run = get_run_or_404(session, run_id)
    edit_run(run, body)
    session.commit()
    return run_outs(session, [run])[0]


@router.delete("/{run_id}", response_model=RunDeleted)
def delete(
    run_id: Id,
    session: SessionDep,
    settings: SettingsDep,
    _token: AdminToken,
    files: Annotated[
        Literal["keep", "delete"],
        Query(description="What to do with the run directory (checkpoints, logs, spool)."),
    ] = "keep",
) -> RunDeleted:
    """Delete a finished run and its rows (admin); its labels stay, without their run."""
    run = get_run_or_404(session, run_id)
    deleted = delete_run(session, run, settings, files == "delete")
    session.commit()
    delete_run_files(deleted)
    return deleted


@router.post("/{run_id}/cancel", response_model=RunOut)
def cancel(
    run_id: Id, session: SessionDep, schedulers: SchedulersDep, _token: AutomationToken
) -> RunOut:
    run = get_run_or_404(session, run_id)
    cancel_run(session, run, schedulers)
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
    return run_events(session, run_id, after, limit)


@router.get("/{run_id}/log", response_model=LogTail)
def log_tail(
    run_id: Id, session: SessionDep, lines: Annotated[int, Query(ge=1, le=5000)] = 200
) -> LogTail:
    run = get_run_or_404(session, run_id)
    path = Path(run.run_dir) / LOG_FILE if run.run_dir else None
    if path is None or not path.is_file():
        return LogTail(run_id=run_id, path=None, lines=[], truncated=False)
    shown, truncated = tail(path, lines)
    return LogTail(run_id=run_id, path=str(path), lines=shown, truncated=truncated)
