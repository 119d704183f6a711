"""Runs, seed groups and their events."""

from datetime import datetime
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    HttpUrl,
    ValidationInfo,
    field_validator,
    model_validator,
)

from backend.schemas.common import NAME_PATTERN, SQL_INT_MAX, InputModel
from trainer.envs.tasks import TASKS
from trainer.methods import METHODS, is_reward_free
from trainer.policy.presets import PRESETS

TaskName = Literal[tuple(sorted(TASKS))]  # type: ignore[valid-type]
MethodName = Literal[tuple(sorted(METHODS))]  # type: ignore[valid-type]
PresetName = Literal[tuple(sorted(PRESETS))]  # type: ignore[valid-type]
RunStatus = Literal["queued", "starting", "running", "succeeded", "failed", "cancelled"]
SchedulerName = Literal["local", "slurm"]


class RunCreate(InputModel):
    """One config trained once per seed: the runs form one group (a seed sweep).

    Left out, β is the paper's for the method and task (the sparse tasks' for a reward-free run),
    ext_coeff the task's; the prompt version is the goal's newest of the kind the method needs
    (pair prompts for ranking, single-caption prompts otherwise).
    """

    name: str = Field(
        default="", max_length=100,
        description="Default: task-method (reward_free-method for a reward-free run).",
    )  # fmt: skip
    task: TaskName = "score"
    method: MethodName = "retrieval"
    goal: str = Field(default="default", min_length=1, max_length=64, pattern=NAME_PATTERN)
    prompt_version_id: int | None = Field(default=None, ge=1, le=SQL_INT_MAX)
    seeds: list[int] = Field(default=[0], min_length=1, max_length=32)
    steps: int = Field(default=1_000_000, ge=1_000, le=10_000_000_000)
    preset: PresetName = "small"
    workers: int | None = Field(default=None, ge=1, le=256)
    device: Literal["cpu", "gpu"] = "cpu"
    beta: float | None = Field(default=None, ge=0, le=100)
    reward_free: bool = Field(
        default=False,
        description="The paper's reward-free agent: the Score task with ext_coeff 0 (ext_coeff 0 "
        "on Score sets it too). Its β defaults to the sparse tasks' (classification 0.4, "
        "retrieval 0.5).",
    )
    ext_coeff: float | None = Field(
        default=None, ge=0, le=100,
        description="Extrinsic reward coefficient. Default: the task's (0.1 Score, 10 the sparse "
        "tasks; 0 when reward_free).",
    )  # fmt: skip
    eta: float = Field(default=0.5, gt=0, lt=1)
    threshold: bool = True
    nu_quantile: float = Field(default=0.5, gt=0, lt=1)
    label_source: Literal["llm", "scripted", "none"] = "llm"
    llm_url: HttpUrl | None = Field(default=None, description="Default: the backend's LLM server.")
    llm_model: str | None = Field(default=None, min_length=1, max_length=256)
    llm_mode: Literal["generate", "score"] = "generate"
    warm_start: bool = False
    scheduler: SchedulerName = "local"
    max_episode_steps: int | None = Field(default=None, ge=10, le=1_000_000)
    save_every_sec: int = Field(
        default=120, ge=5, le=86_400,
        description="Seconds between checkpoints: a resumed run continues from the last one.",
    )  # fmt: skip

    @field_validator("seeds")
    @classmethod
    def _distinct_seeds(cls, seeds: list[int]) -> list[int]:
        if len(set(seeds)) != len(seeds):
            raise ValueError("seeds must be distinct")
        if any(not 0 <= s < 2**31 for s in seeds):
            raise ValueError("seeds must be in [0, 2^31)")
        return seeds

    @field_validator("reward_free")
    @classmethod
    def _reward_free_is_score(cls, reward_free: bool, info: ValidationInfo) -> bool:
        task = info.data.get("task")  # absent when the task itself was refused
        if reward_free and task is not None and task != "score":
            raise ValueError(f"reward-free is the score task without its reward, not {task}")
        return reward_free

    @field_validator("ext_coeff")
    @classmethod
    def _reward_free_has_no_ext(cls, ext_coeff: float | None, info: ValidationInfo) -> float | None:
        if info.data.get("reward_free") and ext_coeff not in (None, 0):
            raise ValueError("a reward-free run has ext_coeff 0")
        return ext_coeff

    @model_validator(mode="after")
    def _reward_free_both_ways(self) -> "RunCreate":
        # One setting, two spellings: either gives a config with reward_free and ext_coeff 0.
        if self.reward_free:
            self.ext_coeff = 0.0
        self.reward_free = is_reward_free(self.task, self.ext_coeff)
        return self

    @model_validator(mode="after")
    def _method_needs(self) -> "RunCreate":
        if self.method == "motif":
            # Offline Motif trains from a model file on the trainer's disk: `oni motif train`.
            raise ValueError("method motif is launched with `oni train --motif-model`, not the API")
        if self.method == "ranking" and self.llm_mode == "score":
            raise ValueError("llm_mode score labels single captions; ranking needs generate")
        return self


class RunOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    group_id: int | None
    name: str
    task: str
    method: str
    seed: int
    status: RunStatus
    scheduler: SchedulerName
    scheduler_id: str | None
    config: dict[str, Any]
    prompt_version_id: int | None
    llm_url: str | None
    llm_model: str | None
    warm_start: bool
    env_steps: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    exit_code: int | None
    exit_reason: str | None
    labels: int = 0  # LLM labels this run stored
    fps: float | None = None  # the newest reported training speed


class RunDetail(RunOut):
    script: str | None = Field(description="The Slurm batch script, for Slurm runs.")


class RunGroupOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    config: dict[str, Any]
    created_at: datetime
    run_ids: list[int]
    statuses: dict[str, int] = Field(description="How many of its runs are in each status.")


class RunsLaunched(BaseModel):
    group: RunGroupOut
    runs: list[RunOut]


class EventOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    run_id: int | None
    kind: str
    message: str
    payload: dict[str, Any]
    created_at: datetime


class LogTail(BaseModel):
    run_id: int
    path: str | None
    lines: list[str]
    truncated: bool = Field(description="True when the log holds more lines than returned.")
