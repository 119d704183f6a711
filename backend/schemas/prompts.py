"""Goals and prompt versions."""

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.schemas.common import Name, PromptKind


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
