"""GET /api/health."""

from typing import Literal

from pydantic import Field

from backend.schemas.common import Schema


class LLMHealth(Schema):
    state: Literal["ok", "busy", "down"] = Field(
        description="busy: no answer to /models in time (llama.cpp answers between completions)."
    )
    models: list[str] = Field(description="The models it serves (when ok).")
    detail: str = Field(description="Why it is busy or down.")


class Health(Schema):
    status: Literal["ok"]
    version: str
    database: str
    llm_url: str | None = None
    llm: LLMHealth | None = Field(
        default=None, description="The LLM server at llm_url, asked now; null without one."
    )
