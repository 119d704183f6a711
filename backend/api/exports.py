"""Full-resolution downloads: a run's or a selection's tables, and a caption search, as CSV or
JSON lines, streamed (backend/services/exports.py)."""

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status
from fastapi.responses import StreamingResponse
from pydantic import Field

from backend.api.deps import SessionFactoryDep
from backend.api.errors import field_error
from backend.schemas.common import Id
from backend.schemas.exports import CaptionExportQuery, ExportFormat, RunExportKind
from backend.services import compare as comparison
from backend.services import exports

router = APIRouter(prefix="/exports", tags=["exports"])

Key = Annotated[str, Field(min_length=1, max_length=128)]
MAX_KEYS = 100


def _download(export: exports.Export, fmt: ExportFormat, name: str) -> StreamingResponse:
    return StreamingResponse(
        exports.encode(export, fmt),
        media_type=exports.MEDIA_TYPES[fmt],
        headers={"Content-Disposition": f'attachment; filename="{name}.{fmt}"'},
    )


@router.get("/caption-search", response_class=StreamingResponse)
def caption_search(
    factory: SessionFactoryDep, query: Annotated[CaptionExportQuery, Query()]
) -> StreamingResponse:
    """Every caption ``GET /api/captions`` finds with the same filters and sort, one row per
    label in the query's label scope, with the override in force; a caption without a label is
    one row with empty label fields."""
    export = exports.caption_search_export(factory, query)
    return _download(export, query.format, "oni-captions")


@router.get("/{kind}", response_class=StreamingResponse)
def run_tables(
    factory: SessionFactoryDep,
    kind: RunExportKind,
    run: Annotated[list[Id], Query(max_length=comparison.MAX_SELECTIONS)] = [],  # noqa: B006
    group: Annotated[list[Id], Query(max_length=comparison.MAX_SELECTIONS)] = [],  # noqa: B006
    key: Annotated[list[Key], Query(max_length=MAX_KEYS)] = [],  # noqa: B006
    format: ExportFormat = "csv",
) -> StreamingResponse:
    """One table of the runs given and of the runs of the groups given: ``metrics`` (every
    point; ``key`` picks series), ``episodes`` (one row per episode record), ``labels`` (the
    runs' LLM labels with their raw answers and the override in force), ``pairs`` (pair
    labels), ``captions`` (the captions each run saw, with its count and the count over all
    runs)."""
    if not run and not group:
        raise field_error(422, "query", "run", "give at least one run or group")
    # A session of its own, closed before the body streams: a request-scoped one would stay
    # checked out (and, on SQLite, keep a read transaction open) for the whole download.
    with factory() as session:
        try:
            selections = comparison.resolve(session, run, group)
        except comparison.NotFoundError as err:
            raise HTTPException(status.HTTP_404_NOT_FOUND, str(err)) from err
    run_ids = list(dict.fromkeys(i for s in selections for i in s.run_ids))
    if kind != "metrics" and key:
        raise field_error(422, "query", "key", "key picks series of a metrics export only")
    export = exports.run_export(factory, kind, run_ids, key)
    where = f"run-{run_ids[0]}" if len(run_ids) == 1 else f"{len(run_ids)}-runs"
    return _download(export, format, f"oni-{kind}-{where}")
