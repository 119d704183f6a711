"""Captions, their LLM labels and human overrides; the caption browser's query and pages."""

import base64
import binascii
import json
from datetime import datetime
from typing import Literal

from pydantic import ConfigDict, Field, ValidationInfo, field_validator

from backend.schemas.common import SQL_INT_MAX, InputModel, Schema

CaptionSort = Literal["seen", "text"]
LabelClass = Literal["helpful", "unhelpful", "unlabelled"]
ParseStatus = Literal["ok", "parse_failure"]
MAX_PAGE = 500
DEFAULT_PAGE = 50
MAX_CURSOR_CHARS = 2048  # a caption is at most 256 bytes; its base64 sort key fits easily


def encode_cursor(sort: CaptionSort, key: int | str, caption_id: int) -> str:
    """The opaque position after a row: its sort key and id (keyset pagination)."""
    raw = json.dumps([sort, key, caption_id], separators=(",", ":")).encode()
    return base64.urlsafe_b64encode(raw).decode()


def decode_cursor(cursor: str, sort: CaptionSort) -> tuple[int | str, int]:
    """The (sort key, id) a cursor stands for; ValueError when it is not one of ``sort``'s."""
    try:
        decoded = json.loads(base64.urlsafe_b64decode(cursor.encode("ascii")))
    except (UnicodeEncodeError, binascii.Error, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError("not a cursor returned by this endpoint") from err
    key_type = int if sort == "seen" else str
    if (
        not isinstance(decoded, list)
        or len(decoded) != 3
        or decoded[0] != sort
        or type(decoded[1]) is not key_type
        or type(decoded[2]) is not int
    ):
        raise ValueError(f"not a cursor of sort={sort!r} returned by this endpoint")
    return decoded[1], decoded[2]


class Page(InputModel):
    """Keyset pagination: ``limit`` rows after ``cursor`` (the previous page's next_cursor)."""

    sort: CaptionSort = "seen"  # before cursor: the cursor's validator reads it
    cursor: str | None = Field(default=None, max_length=MAX_CURSOR_CHARS)
    limit: int = Field(default=DEFAULT_PAGE, ge=1, le=MAX_PAGE)

    @field_validator("cursor")
    @classmethod
    def _cursor_decodes(cls, cursor: str | None, info: ValidationInfo) -> str | None:
        if cursor is not None:
            decode_cursor(cursor, info.data.get("sort", "seen"))
        return cursor


class CaptionQuery(Page):
    """``GET /api/captions``: the filters compose (AND).

    The label scope is ``prompt_version_id`` and ``model``: ``label`` and ``parse_status`` look
    only at labels in that scope, and the items show only those labels. ``label`` uses a human
    override of a (caption, prompt version) instead of its LLM labels. ``run_id`` keeps the
    captions that run saw or labelled.
    """

    q: str | None = Field(default=None, min_length=1, max_length=256)
    prompt_version_id: int | None = Field(default=None, ge=1, le=SQL_INT_MAX)
    model: str | None = Field(default=None, min_length=1, max_length=256)
    run_id: int | None = Field(default=None, ge=1, le=SQL_INT_MAX)
    label: LabelClass | None = None
    parse_status: ParseStatus | None = None


class LabelOut(Schema):
    model_config = ConfigDict(from_attributes=True)

    id: int
    prompt_version_id: int
    model: str
    value: float | None
    parse_status: str
    raw_response: str
    latency_ms: float | None
    run_id: int | None
    created_at: datetime
    mode: str | None = Field(default=None, description="generate or score; null before 0008.")
    failure: str | None = Field(default=None, description="Why the answer gave no label.")


class OverrideIn(InputModel):
    caption_id: int = Field(ge=1, le=SQL_INT_MAX)
    prompt_version_id: int = Field(ge=1, le=SQL_INT_MAX)
    value: float = Field(ge=0, le=1)
    note: str = Field(default="", max_length=2000)


class OverrideOut(Schema):
    model_config = ConfigDict(from_attributes=True)

    id: int
    caption_id: int
    prompt_version_id: int
    value: float
    author: str
    note: str
    created_at: datetime


class OverrideQuery(InputModel):
    """``GET /api/overrides``: newest first."""

    caption_id: int | None = Field(default=None, ge=1, le=SQL_INT_MAX)
    prompt_version_id: int | None = Field(default=None, ge=1, le=SQL_INT_MAX)
    limit: int = Field(default=100, ge=1, le=MAX_PAGE)


class CaptionOut(Schema):
    id: int
    text: str
    seen: int
    labels: list[LabelOut]
    # The newest override in the query's prompt-version scope (any version when unscoped).
    override: OverrideOut | None


class CaptionPage(Schema):
    items: list[CaptionOut]
    next_cursor: str | None


class LabelChange(Schema):
    model: str
    label: LabelOut  # under the version asked about
    against_label: LabelOut  # under ``against``


class ChangedCaption(Schema):
    id: int
    text: str
    seen: int
    changes: list[LabelChange]  # one per model whose label flipped


class ChangedLabelsPage(Schema):
    items: list[ChangedCaption]
    next_cursor: str | None


class ChangedLabelsQuery(Page):
    """``GET /api/prompt-versions/{id}/changed-labels``: captions most seen first."""

    sort: Literal["seen"] = "seen"
    against: int = Field(ge=1, le=SQL_INT_MAX)
    model: str | None = Field(default=None, min_length=1, max_length=256)
