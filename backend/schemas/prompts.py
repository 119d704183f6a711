"""Goals and prompt versions."""

from datetime import datetime
from typing import Annotated, Literal

from pydantic import ConfigDict, Field, StringConstraints, model_validator

from backend.schemas.common import Id, InputModel, Name, PromptKind, Schema
from oni_core.annotations import MAX_CAPTION_CHARS


class GoalOut(Schema):
    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    description: str
    created_at: datetime


class GoalCreate(InputModel):
    name: str = Name
    description: str = Field(min_length=1, max_length=2000)


class PromptVersionOut(Schema):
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
    production: bool = Field(
        default=False,
        description="What a launch of this goal and kind pins when it names no version "
        "(POST .../promote makes a version so; promoting an older one rolls back).",
    )


class PromptVersionCreate(InputModel):
    """A new version: either an edit of ``parent_id`` or the first version of (goal, kind).

    Fields left out of an edit are inherited from the parent.
    """

    parent_id: Id | None = None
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


MAX_TRIAL_CAPTIONS = 20
TrialCaption = Annotated[str, StringConstraints(min_length=1, max_length=MAX_CAPTION_CHARS)]


class PromptTrialIn(InputModel):
    """``POST /api/prompt-versions/try``: a draft asked about captions; nothing is saved.

    The captions are ``captions`` when given, else the ``sample`` most seen ones in SQL.
    """

    goal: str = Name
    kind: Literal["label"] = "label"  # pair drafts need caption pairs; not offered yet
    system_prompt: str = Field(default="", max_length=20000)
    template: str = Field(min_length=1, max_length=20000)
    captions: list[TrialCaption] | None = Field(
        default=None, min_length=1, max_length=MAX_TRIAL_CAPTIONS
    )
    sample: int | None = Field(default=None, ge=1, le=MAX_TRIAL_CAPTIONS)
    mode: Literal["generate", "score"] = "generate"
    max_tokens: int = Field(default=512, ge=1, le=4096, description="generate mode's limit")
    timeout_s: float = Field(default=60.0, gt=0, le=120, description="for the whole trial")

    @model_validator(mode="after")
    def _captions_or_sample(self) -> "PromptTrialIn":
        if self.captions is not None and self.sample is not None:
            raise ValueError("give captions or sample, not both")
        return self


TrialStatus = Literal["ok", "parse_failure", "rejected", "no_answer"]


class PromptTrialResult(Schema):
    caption: str
    label: float | None  # 1 FOO, 0 BAR, P(FOO) in score mode; None unless parse_status is ok
    raw: str
    # no_answer: the LLM did not answer within the trial's timeout.
    parse_status: TrialStatus
    latency_ms: float | None
    seen: int | None  # how often agents saw it; None for a caption SQL does not have
    # The caption's label under the goal's newest saved version, by the same model (LLM only).
    current_label: float | None
    current_parse_status: str | None


class PromptTrialOut(Schema):
    llm_url: str
    model: str
    mode: Literal["generate", "score"]
    current_version_id: int | None  # what current_label refers to
    timed_out: bool
    server_busy: bool = Field(
        default=False,
        description="The server did not answer /models at once (busy with a run's annotation, as "
        "llama.cpp between completions): the trial waited its turn.",
    )
    results: list[PromptTrialResult]
