"""The trainer's endpoints: ingest batches, poll label overrides, stream warm-start labels.

All of them take the run's own token (or an admin's). The ingest body is bounded before it is
read: a declared length past ``MAX_BODY_BYTES`` is a 413, a POST that declares none a 411. A
valid body is validated by pydantic straight from its bytes (``model_validate_json``): FastAPI's
own path (``json.loads`` into dicts, then validating the dicts) took three times as long for a
batch of 1,000 labels, up to a fifth of the request (the ingest budget: >= 10k label rows/s).
"""

from collections.abc import Callable, Coroutine
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Request, Response, status
from fastapi.responses import JSONResponse, StreamingResponse
from fastapi.routing import APIRoute
from pydantic import ValidationError

from backend.api.deps import RunReporterToken, SessionDep, SessionFactoryDep, get_run_or_404
from backend.api.run_labels import ndjson_labels
from backend.schemas.common import Offset
from backend.schemas.ingest import MAX_BODY_BYTES, IngestBatchIn, IngestResult, RunOverride
from backend.services.ingest import IngestError, ingest
from backend.services.run_labels import overrides_after, warm_start_labels


class _BatchRequest(Request):
    """A request whose JSON body FastAPI gets as an ``IngestBatchIn`` validated from the bytes:
    its body parameter takes a model instance as it is (pydantic does not revalidate one)."""

    async def json(self) -> Any:
        try:
            return IngestBatchIn.model_validate_json(await self.body())
        except ValidationError:
            # FastAPI's own path then words the 422 (loc "body", ...) as for any endpoint, and
            # reports it after the token check, as before.
            return await super().json()


class _BoundedBodyRoute(APIRoute):
    """Refuses bodies over MAX_BODY_BYTES before FastAPI reads them into memory; hands the
    ingest POST to FastAPI as a ``_BatchRequest``."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def bounded(request: Request) -> Response:
            declared = request.headers.get("content-length")
            if request.method == "POST" and declared is None:
                return _refuse(status.HTTP_411_LENGTH_REQUIRED, "give the body's Content-Length")
            if declared is not None and (not declared.isdigit() or int(declared) > MAX_BODY_BYTES):
                return _refuse(
                    status.HTTP_413_CONTENT_TOO_LARGE,
                    f"an ingest body is at most {MAX_BODY_BYTES} bytes; send smaller batches",
                )
            if request.method == "POST":
                request = _BatchRequest(request.scope, request.receive)
            return await handler(request)

        return bounded


def _refuse(code: int, detail: str) -> JSONResponse:
    return JSONResponse(status_code=code, content={"detail": detail})


router = APIRouter(prefix="/runs", tags=["ingest"], route_class=_BoundedBodyRoute)


@router.post("/{run_id}/ingest", response_model=IngestResult)
def ingest_batch(
    run_id: int, batch: IngestBatchIn, session: SessionDep, _token: RunReporterToken
) -> IngestResult:
    """Apply one batch of the trainer's metrics, labels, pair labels, caption counts and events,
    all or nothing. A batch id seen before for this run writes nothing (``applied: false``)."""
    run = get_run_or_404(session, run_id)
    try:
        result = ingest(session, run, batch)
    except IngestError as error:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            [{"loc": list(error.loc), "msg": error.message, "type": "ingest_error"}],
        ) from None
    session.commit()
    return result


@router.get("/{run_id}/overrides", response_model=list[RunOverride])
def overrides(
    run_id: int,
    session: SessionDep,
    _token: RunReporterToken,
    after: Annotated[Offset, Query(description="the last override id already seen")] = 0,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 1_000,
) -> list[dict[str, Any]]:
    """Human label overrides of the run's prompt version with id > ``after``, oldest first."""
    return overrides_after(session, get_run_or_404(session, run_id), after, limit)


@router.get(
    "/{run_id}/warm-start",
    response_class=StreamingResponse,
    responses={200: {"content": {"application/x-ndjson": {}}}},
)
def warm_start(
    run_id: int, session: SessionDep, factory: SessionFactoryDep, _token: RunReporterToken
) -> StreamingResponse:
    """Every ok label of the run's prompt version and LLM model, as NDJSON lines
    ``{"caption", "value"}`` (the newest human override of a caption replaces its value)."""
    get_run_or_404(session, run_id)
    return ndjson_labels(factory, run_id, warm_start_labels)
