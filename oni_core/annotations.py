"""Annotation records: what the annotator writes to its sink (a file, or the ingest API)."""

from datetime import datetime
from typing import Annotated, Literal

from pydantic import ConfigDict, Field, StringConstraints

from oni_core.schema import Schema

# Bounds of the SQL columns the records land in (a longer value would fail in the database).
MAX_CAPTION_CHARS = 1024  # NetHack messages are 256 bytes; room for other environments
MAX_RAW_CHARS = 200_000  # a generate-mode answer and its follow-up, at max_tokens 4096 each
MAX_MODEL_CHARS = 256  # labels.model
CaptionText = Annotated[str, StringConstraints(max_length=MAX_CAPTION_CHARS)]
Preference = Literal[0, 1, 2]  # 0 tie, 1 caption_a, 2 caption_b


class AnnotationRecord(Schema):
    """One LLM answer, as the annotator writes it to its sink (a file, or the ingest API).

    ``status`` is ``ok`` (a label), ``parse_failure`` (the answer, and the follow-up question's
    answer, named no label) or ``rejected`` (the server refused the request); only ``ok``
    records carry a value, and only they become labels.
    """

    model_config = ConfigDict(extra="forbid")

    run_id: int | None = None
    prompt_version_id: int | None = None
    goal: str = Field(max_length=64)
    prompt_sha256: str = Field(max_length=64)
    model: str = Field(min_length=1, max_length=MAX_MODEL_CHARS)
    mode: Literal["generate", "score"]
    status: Literal["ok", "parse_failure", "rejected"]
    failure: str | None = Field(default=None, max_length=10_000)
    raw: str = Field(max_length=MAX_RAW_CHARS)
    latency_s: float = Field(ge=0)
    llm_calls: int = Field(ge=0)  # 2 when a follow-up question was asked; 0 for a free tie
    created_at: datetime


class LabelRecord(AnnotationRecord):
    kind: Literal["label"] = "label"
    caption: CaptionText
    value: float | None = Field(default=None, ge=0, le=1)  # 1 FOO, 0 BAR, or P(FOO) in score mode


class PairLabelRecord(AnnotationRecord):
    kind: Literal["pair"] = "pair"
    caption_a: CaptionText
    caption_b: CaptionText
    preference: Preference | None = None
