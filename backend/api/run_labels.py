"""``GET /api/runs/{run_id}/labels/own``: a trainer's own labels back from SQL when it starts again.

NDJSON lines ``{"caption", "value"}``, streamed with a session of its own
(the request's is closed once the endpoint has returned). ``ndjson_labels`` is the streaming
half, for any label query of a run.
"""

import json
from collections.abc import Callable, Iterable, Iterator

from fastapi import APIRouter
from fastapi.responses import StreamingResponse
from sqlalchemy.orm import Session, sessionmaker

from backend.api.deps import RunReporterToken, SessionDep, SessionFactoryDep, get_run_or_404
from backend.db.models import Run
from backend.db.session import session_scope
from backend.schemas.common import Id
from backend.services.run_labels import own_labels

LINES_PER_CHUNK = 1_000

router = APIRouter(prefix="/runs", tags=["ingest"])


def ndjson_labels(
    factory: sessionmaker[Session],
    run_id: Id,
    labels: Callable[[Session, Run], Iterable[tuple[str, float]]],
) -> StreamingResponse:
    """``labels(session, run)`` as NDJSON ``{"caption", "value"}`` lines, a chunk at a time."""

    def lines() -> Iterator[bytes]:
        for session in session_scope(factory):
            run = session.get(Run, run_id)
            assert run is not None  # checked by the endpoint before it returned
            buffer: list[str] = []
            for caption, value in labels(session, run):
                buffer.append(json.dumps({"caption": caption, "value": value}) + "\n")
                if len(buffer) >= LINES_PER_CHUNK:
                    yield "".join(buffer).encode()
                    buffer.clear()
            if buffer:
                yield "".join(buffer).encode()

    return StreamingResponse(lines(), media_type="application/x-ndjson")


@router.get(
    "/{run_id}/labels/own",
    response_class=StreamingResponse,
    responses={200: {"content": {"application/x-ndjson": {}}}},
)
def run_own_labels(
    run_id: Id, session: SessionDep, factory: SessionFactoryDep, _token: RunReporterToken
) -> StreamingResponse:
    """Every ok label this run stored, as NDJSON lines ``{"caption", "value"}``: what a resumed
    trainer puts back in its hash table before it asks the LLM anything."""
    get_run_or_404(session, run_id)
    return ndjson_labels(factory, run_id, own_labels)
