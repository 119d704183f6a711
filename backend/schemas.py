"""Wire contracts of the REST API (pydantic), shared by the backend and its clients."""

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

PromptKind = Literal["label", "pair"]
Role = Literal["admin", "automation"]
Name = Field(min_length=1, max_length=64, pattern=r"^[a-z0-9][a-z0-9_-]*$")


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    database: str
    llm_url: str | None = None


class GoalOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    description: str
    created_at: datetime


class GoalCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Name
    description: str = Field(min_length=1, max_length=2000)


class PromptVersionOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    goal: str = Field(validation_alias="goal_name")
    kind: PromptKind
    version: int
    system_prompt: str
    template: str
    parser: str
    parent_id: int | None
    author: str
    note: str
    created_at: datetime


class PromptVersionCreate(BaseModel):
    """A new version: either an edit of ``parent_id`` or the first version of (goal, kind).

    Fields left out of an edit are inherited from the parent.
    """

    model_config = ConfigDict(extra="forbid")

    parent_id: int | None = None
    goal: str | None = None
    kind: PromptKind | None = None
    template: str | None = Field(default=None, min_length=1, max_length=20000)
    system_prompt: str | None = Field(default=None, max_length=20000)
    note: str = Field(default="", max_length=2000)

    @model_validator(mode="after")
    def _parent_or_goal(self) -> "PromptVersionCreate":
        if self.parent_id is None and (self.goal is None or self.kind is None):
            raise ValueError("give parent_id (to edit a version) or both goal and kind")
        if self.parent_id is not None and (self.goal is not None or self.kind is not None):
            raise ValueError("an edit takes goal and kind from parent_id; do not give them")
        if self.parent_id is None and self.template is None:
            raise ValueError("a first version needs a template")
        return self


class TokenCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=128)
    role: Role


class TokenCreated(BaseModel):
    id: int
    name: str
    role: Role
    token: str = Field(description="The secret; shown only in this response.")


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
