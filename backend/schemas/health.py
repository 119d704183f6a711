"""GET /api/health."""

from typing import Literal

from pydantic import BaseModel


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    database: str
    llm_url: str | None = None
