"""Live updates as Server-Sent Events: one stream per run, one for the run list, with FastAPI's
own SSE support (``EventSourceResponse``: framing, ``: ping`` keep-alives every 15 s).

The streams poll SQL (every ``POLL_S``) rather than listening to in-process signals: ingest and
status changes come from requests, the supervisor thread or another backend process, and the
database is the one place that sees all of them. A client loads history through the REST API,
then follows the stream, which starts at "now".

Every message carries an id, the stream's position after it; a client that reconnects with it
in ``Last-Event-ID`` (EventSource does so by itself) resumes there, so a dropped connection
loses no point, label or event and repeats none. A run stream's id is ``m<metric id>-l<label
id>-e<event id>``, the newest row of each sent. A fresh run stream's first message,
``position``, has the counts of points per key stored up to where it starts: a client whose
history holds ``stored`` points of a key knows the first ``stored - count`` live points of it
are already there, however the history request and the stream interleave. A run stream sends
the run's ``status`` after the rows of each poll (a resumed one too). The run list's id is the
newest ``updated_at`` sent; a resumed list stream first sends every run changed since then.
"""

import asyncio
import re
from collections.abc import AsyncIterator, Callable
from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header
from fastapi.sse import EventSourceResponse, ServerSentEvent
from pydantic import BaseModel
from sqlalchemy.orm import Session, sessionmaker

from backend.api.deps import SessionFactoryDep, get_run_or_404
from backend.api.errors import field_error
from backend.db.models import FINAL_STATUSES, Run
from backend.schemas.common import Id
from backend.services import live
from backend.services.run_views import run_outs

router = APIRouter(tags=["live"])

POLL_S = 1.0
MAX_POINTS_PER_MESSAGE = 5000
RUN_CURSOR = re.compile(r"m(\d{1,19})-l(\d{1,19})-e(\d{1,19})")
LastEventId = Annotated[str | None, Header(max_length=64)]


class RunCursor(BaseModel):
    """The newest metric point, label and event of the run a stream has sent; its status."""

    metric: int = 0
    label: int = 0
    event: int = 0
    state: tuple[Any, ...] | None = None

    @property
    def event_id(self) -> str:
        return f"m{self.metric}-l{self.label}-e{self.event}"


def _existing_run(run_id: Id, factory: SessionFactoryDep) -> int:
    # Its own short session: a request-scoped one would stay open as long as the stream.
    with factory() as session:
        get_run_or_404(session, run_id)
    return run_id


def _resume_at(last_event_id: LastEventId = None) -> RunCursor | None:
    if last_event_id is None:
        return None
    match = RUN_CURSOR.fullmatch(last_event_id)
    if match is None:
        raise field_error(422, "header", "last-event-id", "not an id this stream sent")
    return RunCursor(metric=int(match[1]), label=int(match[2]), event=int(match[3]))


def _resume_since(last_event_id: LastEventId = None) -> datetime | None:
    if last_event_id is None:
        return None
    try:
        return live.utc(datetime.fromisoformat(last_event_id))
    except ValueError:
        raise field_error(422, "header", "last-event-id", "not an id this stream sent") from None


# Dependencies, not checks in the endpoints: a generator's errors come after the response began.
@router.get("/runs/{run_id}/stream", response_class=EventSourceResponse)
async def run_stream(
    run_id: Annotated[int, Depends(_existing_run)],
    factory: SessionFactoryDep,
    resume: Annotated[RunCursor | None, Depends(_resume_at)],
) -> AsyncIterator[ServerSentEvent]:
    """Events ``status`` (the run), ``metrics`` (new points), ``labels`` (new labels) and
    ``events`` (lifecycle); the stream ends after the run's final status. Send a message's id
    back as ``Last-Event-ID`` to resume after it."""
    yield ServerSentEvent(comment="connected")
    if resume is None:
        cursor, counts = await asyncio.to_thread(_run_cursor, factory, run_id)
        yield ServerSentEvent(event="position", data={"counts": counts}, id=cursor.event_id)
    else:
        cursor = resume
    async for message in _follow(factory, lambda s: _run_updates(s, run_id, cursor)):
        yield message


@router.get("/stream/runs", response_class=EventSourceResponse)
async def runs_stream(
    factory: SessionFactoryDep, since: Annotated[datetime | None, Depends(_resume_since)]
) -> AsyncIterator[ServerSentEvent]:
    """Event ``runs``: the runs whose status or progress changed since the last message."""
    seen = await asyncio.to_thread(_baseline, factory, since)
    newest = [since]
    yield ServerSentEvent(comment="connected")
    async for message in _follow(factory, lambda s: _run_list_updates(s, seen, newest)):
        yield message


async def _follow(
    factory: sessionmaker[Session],
    updates: Callable[[Session], tuple[list[ServerSentEvent], bool, bool]],
) -> AsyncIterator[ServerSentEvent]:
    """Polls ``updates`` (messages, whether the stream is done, whether more is waiting)."""
    while True:
        messages, done, more = await asyncio.to_thread(_in_session, factory, updates)
        for message in messages:
            yield message
        if done:
            return
        if not more:  # a backlog (a resumed stream) is sent at once, not a batch a second
            await asyncio.sleep(POLL_S)


def _in_session(factory: sessionmaker[Session], updates: Callable[[Session], Any]) -> Any:
    with factory() as session:
        return updates(session)


def _run_cursor(factory: sessionmaker[Session], run_id: Id) -> tuple[RunCursor, dict[str, int]]:
    with factory() as session:
        (metric, label, event), counts = live.stream_start(session, run_id)
    return RunCursor(metric=metric, label=label, event=event), counts


def _run_updates(
    session: Session, run_id: Id, cursor: RunCursor
) -> tuple[list[ServerSentEvent], bool, bool]:
    run = session.get(Run, run_id)
    if run is None:
        return [ServerSentEvent(event="deleted", data={"run_id": run_id})], True, False
    messages = []

    def send(event: str, data: Any) -> None:
        messages.append(ServerSentEvent(event=event, data=data, id=cursor.event_id))

    # Read before the rows: rows written before a final status are then read in this poll.
    state = (run.status, run.env_steps, run.exit_code)
    rows = live.rows_after(
        session, run_id, cursor.metric, cursor.label, cursor.event, MAX_POINTS_PER_MESSAGE
    )
    points, labels, events = rows.points, rows.labels, rows.events
    if points:
        cursor.metric = points[-1].id
        send("metrics", [
            {"key": p.key, "env_step": p.env_step, "wall_time": p.wall_time, "value": p.value}
            for p in points
        ])  # fmt: skip
    if labels:
        cursor.label = labels[-1].id
        send("labels", [
            {"id": r.id, "caption_id": r.caption_id, "value": r.value,
             "parse_status": r.parse_status}
            for r in labels
        ])  # fmt: skip
    if events:
        cursor.event = events[-1].id
        send("events", [
            {"id": e.id, "kind": e.kind, "message": e.message, "payload": e.payload,
             "created_at": e.created_at}
            for e in events
        ])  # fmt: skip
    more = MAX_POINTS_PER_MESSAGE in (len(points), len(labels), len(events))
    if state != cursor.state and not more:
        # After the rows, once caught up: a client may close on a final status, and the rows
        # written before it have then all been sent.
        cursor.state = state
        send("status", run_outs(session, [run])[0].model_dump(mode="json"))
    return messages, run.status in FINAL_STATUSES and not more, more


def _baseline(factory: sessionmaker[Session], since: datetime | None) -> dict[int, tuple[Any, ...]]:
    """What the client has: every run as it is now ("now" is where a stream starts), less the
    runs changed at or after ``since`` when it resumes."""
    with factory() as session:
        state = live.run_list_state(session)
    if since is None:
        return state
    return {run_id: row for run_id, row in state.items() if row[2] < since}


def _run_list_updates(
    session: Session, seen: dict[int, tuple[Any, ...]], newest: list[datetime | None]
) -> tuple[list[ServerSentEvent], bool, bool]:
    state = live.run_list_state(session)
    changed = [run_id for run_id, row in state.items() if seen.get(run_id) != row]
    seen.update(state)
    if not changed:
        return [], False, False
    stamps = [state[run_id][2] for run_id in changed]
    latest = max(stamps if newest[0] is None else [*stamps, newest[0]])
    newest[0] = latest
    data = [r.model_dump(mode="json") for r in run_outs(session, live.runs_by_id(session, changed))]
    return [ServerSentEvent(event="runs", data=data, id=latest.isoformat())], False, False
