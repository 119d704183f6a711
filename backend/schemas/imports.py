"""POST /api/runs/import: a run trained outside the backend (a standalone `oni train`, or one
copied from another cluster) becomes a run of it; `oni import DIR` sends this."""

from typing import Literal

from pydantic import Field

from backend.schemas.common import SQL_INT_MAX, InputModel, Schema
from backend.schemas.runs import RunCreate, RunOut


class PromptText(InputModel):
    system_prompt: str = Field(max_length=20000)
    template: str = Field(min_length=1, max_length=20000)


class RunImport(InputModel):
    run: RunCreate = Field(description="What the run trained with, one seed (its config.json).")
    status: Literal["succeeded", "failed", "cancelled"] = Field(
        description="How the trainer ended: its exit status 0, another, or no word of an end."
    )
    exit_code: int | None = Field(
        default=None, ge=-SQL_INT_MAX - 1, le=SQL_INT_MAX,
        description="The trainer's exit status (a signal as its negative number).",
    )  # fmt: skip
    path: str | None = Field(
        default=None, max_length=4096,
        description="The run's directory (`oni train --out`) on the backend's host, copied into "
        "the backend's runs directory (admin token). Left out: records only, no files.",
    )  # fmt: skip
    prompt: PromptText | None = Field(
        default=None,
        description="The text the run's labels were made with: the prompt version of run.goal "
        "with this exact text, or a new version of it (not made the launch default).",
    )  # fmt: skip


class RunImported(Schema):
    run: RunOut
    token: str = Field(description="The run's token, for shipping its records (ingest).")
    files: Literal["copied", "none"]
    prompt_version_created: bool
