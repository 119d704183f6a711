"""Exports: the file formats, and the caption browser's query as an export takes it."""

from typing import Literal

from backend.schemas.captions import CaptionQuery

ExportFormat = Literal["csv", "jsonl"]
RunExportKind = Literal["metrics", "episodes", "labels", "pairs", "captions"]


class CaptionExportQuery(CaptionQuery):
    """``GET /api/exports/caption-search``: the caption browser's filters and sort, every page
    from ``cursor`` on (``limit`` is ignored: an export has no pages)."""

    format: ExportFormat = "csv"
