"""Ingest bodies as a trainer's reporter sends them: label and pair records, and the POST."""

from datetime import UTC, datetime
from typing import Any

from fastapi.testclient import TestClient


def label(caption: str, value: float | None = 1.0, **fields: Any) -> dict[str, Any]:
    status = "ok" if value is not None else "parse_failure"
    return {
        "kind": "label", "caption": caption, "value": value, "goal": "default",
        "prompt_sha256": "0" * 64, "model": "test-model", "mode": "generate", "status": status,
        "raw": f"<label> {'FOO' if value else 'BAR'} </label>", "latency_s": 0.25,
        "llm_calls": 1, "created_at": datetime.now(UTC).isoformat(), **fields,
    }  # fmt: skip


def pair(a: str, b: str, preference: int = 1, **fields: Any) -> dict[str, Any]:
    record = label(a, **fields)
    del record["caption"], record["value"]
    return {**record, "kind": "pair", "caption_a": a, "caption_b": b, "preference": preference}


def post(client: TestClient, run_id: int, headers: dict[str, str], batch_id: str, **body: Any):
    return client.post(
        f"/api/runs/{run_id}/ingest", json={"batch_id": batch_id, **body}, headers=headers
    )
