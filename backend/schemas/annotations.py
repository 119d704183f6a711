"""Annotation records: what the annotator writes to its sink (a file, or the ingest API)."""

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class AnnotationRecord(BaseModel):
    """One LLM answer, as the annotator writes it to its sink (a file, or the ingest API).

    ``status`` is ``ok`` (a label), ``parse_failure`` (the answer, and the follow-up question's
    answer, named no label) or ``rejected`` (the server refused the request); only ``ok``
    records carry a value, and only they become labels.
    """

    model_config = ConfigDict(extra="forbid")

    run_id: int | None = None
    prompt_version_id: int | None = None
    goal: str
    prompt_sha256: str
    model: str
    mode: Literal["generate", "score"]
    status: Literal["ok", "parse_failure", "rejected"]
    failure: str | None = None
    raw: str
    latency_s: float = Field(ge=0)
    llm_calls: int = Field(ge=0)  # 2 when a follow-up question was asked; 0 for a free tie
    created_at: datetime


class LabelRecord(AnnotationRecord):
    kind: Literal["label"] = "label"
    caption: str
    value: float | None = Field(default=None, ge=0, le=1)  # 1 FOO, 0 BAR, or P(FOO) in score mode


class PairLabelRecord(AnnotationRecord):
    kind: Literal["pair"] = "pair"
    caption_a: str
    caption_b: str
    preference: Literal[0, 1, 2] | None = None  # 0 tie, 1 caption_a, 2 caption_b
