"""Annotator sink lines (oni_core.annotations records, one JSON object a line) for the
tests that read a sink the way `oni motif train` does."""

from datetime import UTC, datetime

from oni_core.annotations import PairLabelRecord

PROMPT_SHA256 = "ab" * 32
# What every record of these sinks shares: one goal, prompt, model and mode.
SINK_FIELDS = {
    "goal": "default",
    "prompt_sha256": PROMPT_SHA256,
    "model": "stub-llm",
    "mode": "generate",
    "raw": "",
    "latency_s": 0.1,
    "llm_calls": 1,
    "created_at": datetime(2025, 1, 1, tzinfo=UTC),
}


def pair_line(a: str, b: str, preference: int | None, status: str = "ok") -> str:
    """One pair record (preference 0 tie, 1 caption_a, 2 caption_b) as a sink line."""
    return PairLabelRecord(
        caption_a=a, caption_b=b, preference=preference, status=status, **SINK_FIELDS
    ).model_dump_json()
