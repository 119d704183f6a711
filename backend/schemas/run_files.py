"""GET /api/runs/{id}/files."""

from datetime import datetime
from typing import Literal

from pydantic import Field

from backend.schemas.common import Schema


class RunFileOut(Schema):
    model_config = {"from_attributes": True}

    path: str = Field(description="Relative to the run directory; download it under .../files/.")
    size: int
    modified: datetime
    kind: Literal["checkpoint", "tensorboard", "records", "log", "config", "other"]


class RunFiles(Schema):
    run_id: int
    run_dir: str | None = Field(description="Where the run's files are, on the backend's host.")
    tensorboard: str | None = Field(description="The command that opens its TensorBoard logs.")
    files: list[RunFileOut]
    truncated: bool = Field(description="More files than a listing holds (2,000).")
