"""What a trainer's reporter sends (``POST /api/runs/{run_id}/ingest``) and reads back (label
overrides, the warm-start labels).

A batch is a byte range of one run-dir file (``batch_id`` names it), so a re-sent batch is
recognised and applied once. The bounds below are the API's: a batch past them is a 422 naming
the field, a body past ``MAX_BODY_BYTES`` a 413.
"""

from typing import Annotated, Any

from pydantic import ConfigDict, Field

from backend.schemas.common import Schema
from oni_core.annotations import CaptionText, LabelRecord, PairLabelRecord

MAX_METRICS = 50_000
MAX_LABELS = 10_000
MAX_PAIR_LABELS = 10_000
MAX_CAPTION_COUNTS = 50_000
MAX_EVENTS = 1_000
MAX_BODY_BYTES = 64 * 1024 * 1024
CountDelta = Annotated[int, Field(ge=1, le=2**40)]


class MetricPoint(Schema):
    model_config = ConfigDict(extra="forbid")

    key: str = Field(min_length=1, max_length=128)
    env_step: int = Field(ge=0, le=2**62)
    wall_time: float = Field(allow_inf_nan=False)
    # Non-finite values have no place on a curve (and SQLite would store NaN as NULL).
    value: float = Field(allow_inf_nan=False)


class EventIn(Schema):
    model_config = ConfigDict(extra="forbid")

    kind: str = Field(min_length=1, max_length=64)
    message: str = Field(default="", max_length=10_000)
    payload: dict[str, Any] = Field(default_factory=dict)


class IngestBatchIn(Schema):
    model_config = ConfigDict(extra="forbid")

    # "<file>:<start>-<end>" from the trainer's reporter; any unique string from other clients.
    batch_id: str = Field(min_length=1, max_length=128)
    metrics: list[MetricPoint] = Field(default_factory=list, max_length=MAX_METRICS)
    labels: list[LabelRecord] = Field(default_factory=list, max_length=MAX_LABELS)
    pair_labels: list[PairLabelRecord] = Field(default_factory=list, max_length=MAX_PAIR_LABELS)
    # caption -> how many more times the agent saw it since the last batch.
    caption_counts: dict[CaptionText, CountDelta] = Field(
        default_factory=dict, max_length=MAX_CAPTION_COUNTS
    )
    events: list[EventIn] = Field(default_factory=list, max_length=MAX_EVENTS)


class IngestResult(Schema):
    batch_id: str
    applied: bool  # false: this batch had been applied before, nothing was written now
    rows: int  # rows the batch wrote (or wrote the first time, for a replay)


class RunOverride(Schema):
    """A human label a trainer takes in: the caption and its value (the dashboard's OverrideOut
    says who set it, when, and why)."""

    id: int
    caption: str
    value: float


class WarmStartLabel(Schema):
    """One line of the warm-start NDJSON stream."""

    caption: str
    value: float
