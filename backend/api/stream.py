"""Live updates as Server-Sent Events: one stream per run, one for the run list.

The streams poll SQL (every ``POLL_S``) rather than listening to in-process signals: ingest and
status changes come from requests, the supervisor thread or another backend process, and the
database is the one place that sees all of them. A client loads history through the REST API,
then follows the stream, which starts at "now".
"""

import asyncio
import json
from collections.abc import AsyncIterator, Callable
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse
from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from backend.api.deps import SessionDep, get_run_or_404
from backend.api.runs import run_outs
from backend.db.models import FINAL_STATUSES, Event, Label, Metric, Run
from backend.schemas.common import Id

router = APIRouter(tags=["live"])

POLL_S = 1.0
HEARTBEAT_S = 15.0
MAX_POINTS_PER_MESSAGE = 5000
HEADERS = {"Cache-Control": "no-cache", "X-Accel-Buffering": "no"}


def _sse(event: str, data: Any) -> str:
    return f"event: {event}\ndata: {json.dumps(data, default=str)}\n\n"


@router.get("/runs/{run_id}/stream", response_class=StreamingResponse)
async def run_stream(run_id: Id, request: Request, session: SessionDep) -> StreamingResponse:
    """Events ``status`` (the run), ``metrics`` (new points), ``labels`` (new labels) and
    ``events`` (lifecycle); the stream ends after the run's final status."""
    get_run_or_404(session, run_id)
    factory = request.app.state.session_factory
    cursor = await asyncio.to_thread(_run_cursor, factory, run_id)
    return StreamingResponse(
        _follow(request, factory, lambda s: _run_updates(s, run_id, cursor)),
        media_type="text/event-stream",
        headers=HEADERS,
    )


@router.get("/stream/runs", response_class=StreamingResponse)
async def runs_stream(request: Request) -> StreamingResponse:
    """Event ``runs``: the runs whose status or progress changed since the last message."""
    factory = request.app.state.session_factory
    # The baseline is "now": history comes from GET /runs.
    seen = await asyncio.to_thread(_baseline, factory)
    return StreamingResponse(
        _follow(request, factory, lambda s: _run_list_updates(s, seen)),
        media_type="text/event-stream",
        headers=HEADERS,
    )


async def _follow(
    request: Request,
    factory: sessionmaker[Session],
    updates: Callable[[Session], tuple[list[str], bool]],
) -> AsyncIterator[str]:
    idle = 0.0
    yield ": connected\n\n"
    while not await request.is_disconnected():
        messages, done = await asyncio.to_thread(_in_session, factory, updates)
        for message in messages:
            yield message
        if done:
            return
        idle = 0.0 if messages else idle + POLL_S
        if idle >= HEARTBEAT_S:  # keeps proxies from closing a quiet stream
            idle = 0.0
            yield ": heartbeat\n\n"
        await asyncio.sleep(POLL_S)


def _in_session(
    factory: sessionmaker[Session], updates: Callable[[Session], tuple[list[str], bool]]
) -> tuple[list[str], bool]:
    with factory() as session:
        return updates(session)


def _run_cursor(factory: sessionmaker[Session], run_id: Id) -> dict[str, Any]:
    with factory() as session:

        def newest(column: Any, where: Any) -> int:
            return session.scalar(select(func.max(column)).where(where)) or 0

        return {
            "metric": newest(Metric.id, Metric.run_id == run_id),
            "label": newest(Label.id, Label.run_id == run_id),
            "event": newest(Event.id, Event.run_id == run_id),
            "state": None,
        }


def _run_updates(session: Session, run_id: Id, cursor: dict[str, Any]) -> tuple[list[str], bool]:
    run = session.get(Run, run_id)
    if run is None:
        return [_sse("deleted", {"run_id": run_id})], True
    messages = []
    state = (run.status, run.env_steps, run.exit_code)
    if state != cursor["state"]:
        cursor["state"] = state
        messages.append(_sse("status", run_outs(session, [run])[0].model_dump(mode="json")))
    points = session.execute(
        select(Metric.id, Metric.key, Metric.env_step, Metric.wall_time, Metric.value)
        .where(Metric.run_id == run_id, Metric.id > cursor["metric"])
        .order_by(Metric.id)
        .limit(MAX_POINTS_PER_MESSAGE)
    ).all()
    if points:
        cursor["metric"] = points[-1].id
        messages.append(_sse("metrics", [
            {"key": p.key, "env_step": p.env_step, "wall_time": p.wall_time, "value": p.value}
            for p in points
        ]))  # fmt: skip
    labels = session.execute(
        select(Label.id, Label.caption_id, Label.value, Label.parse_status)
        .where(Label.run_id == run_id, Label.id > cursor["label"])
        .order_by(Label.id)
        .limit(MAX_POINTS_PER_MESSAGE)
    ).all()
    if labels:
        cursor["label"] = labels[-1].id
        messages.append(_sse("labels", [
            {"id": r.id, "caption_id": r.caption_id, "value": r.value,
             "parse_status": r.parse_status}
            for r in labels
        ]))  # fmt: skip
    events = list(
        session.scalars(
            select(Event)
            .where(Event.run_id == run_id, Event.id > cursor["event"])
            .order_by(Event.id)
        )
    )
    if events:
        cursor["event"] = events[-1].id
        messages.append(_sse("events", [
            {"id": e.id, "kind": e.kind, "message": e.message, "payload": e.payload,
             "created_at": e.created_at}
            for e in events
        ]))  # fmt: skip
    return messages, run.status in FINAL_STATUSES


def _baseline(factory: sessionmaker[Session]) -> dict[int, tuple[Any, ...]]:
    with factory() as session:
        return _run_list_state(session)


def _run_list_state(session: Session) -> dict[int, tuple[Any, ...]]:
    rows = session.execute(select(Run.id, Run.status, Run.env_steps, Run.updated_at)).all()
    return {r.id: tuple(r[1:]) for r in rows}


def _run_list_updates(session: Session, seen: dict[int, tuple[Any, ...]]) -> tuple[list[str], bool]:
    state = _run_list_state(session)
    changed = [run_id for run_id, row in state.items() if seen.get(run_id) != row]
    seen.update(state)
    if not changed:
        return [], False
    runs = list(session.scalars(select(Run).where(Run.id.in_(changed)).order_by(Run.id)))
    return [_sse("runs", [r.model_dump(mode="json") for r in run_outs(session, runs)])], False
