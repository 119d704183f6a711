"""Runs, seed groups and their events."""

import base64
import binascii
import json
from datetime import datetime
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    ConfigDict,
    Field,
    HttpUrl,
    ValidationInfo,
    create_model,
    field_validator,
    model_validator,
)

from backend.schemas.common import NAME_PATTERN, SQL_INT_MAX, InputModel, Schema
from oni_core.presets import PRESETS
from oni_core.tasks import TASKS
from trainer.methods import LAUNCH_OPTIONS, LAUNCHABLE_METHODS, METHOD_SPECS, is_reward_free
from trainer.options import Option

if TYPE_CHECKING:  # a Literal built at run time is no type to mypy: there, plain strings
    TaskName = str
    MethodName = str
    PresetName = str
else:
    TaskName = Literal[tuple(sorted(TASKS))]
    MethodName = Literal[tuple(sorted(LAUNCHABLE_METHODS))]
    PresetName = Literal[tuple(sorted(PRESETS))]
LLMMode = Literal["generate", "score"]  # the annotator's two ways to ask (docs/annotator.md)
RunStatus = Literal["queued", "starting", "running", "succeeded", "failed", "cancelled"]
SchedulerName = Literal["local", "slurm"]


def launch_field(option: Option) -> tuple[Any, Any]:
    """The RunCreate field of a launchable trainer option: its type (its choices a Literal, None
    allowed where its default is None), default, bounds and help, all from the option."""
    kind: Any = Literal[option.choices] if option.choices else option.type
    if option.default is None:
        kind = kind | None
    return kind, Field(
        default=option.default, title=option.title or None, description=option.help,
        ge=option.ge, gt=option.gt, le=option.le, lt=option.lt,
    )  # fmt: skip


if TYPE_CHECKING:  # fields made at run time are no fields to mypy; none reads them by name
    LaunchOptions = InputModel
else:
    # The trainer options a launch may set per run (trainer/methods.py, LAUNCH_OPTIONS).
    LaunchOptions = create_model(
        "LaunchOptions", __base__=InputModel, **{o.name: launch_field(o) for o in LAUNCH_OPTIONS}
    )


class RunCreate(LaunchOptions):
    """One config trained once per seed: the runs form one group (a seed sweep).

    Left out, β is the paper's for the method and task (the sparse tasks' for a reward-free run),
    ext_coeff the task's; the prompt version is the goal's newest of the kind the method needs
    (pair prompts for ranking, single-caption prompts otherwise). The method's knobs (eta,
    rm_priority, llm_concurrency, ...) are the trainer's launchable options, with its defaults
    and bounds (trainer/methods.py); GET /api/defaults lists them and the methods that read each.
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
    label_source: Literal["llm", "scripted", "none"] = "llm"
    llm_url: HttpUrl | None = Field(default=None, description="Default: the backend's LLM server.")
    llm_model: str | None = Field(default=None, min_length=1, max_length=256)
    llm_mode: LLMMode | None = Field(
        default=None,
        description="Default: what the run's LLM server serves well: score on llama.cpp (the "
        "embedded CPU server), the paper's generate elsewhere (vLLM). GET /api/defaults says "
        "which for the backend's server, and why.",
    )
    llm_max_tokens: int | None = Field(
        default=None, ge=16, le=32_768,
        description="Generate mode: the longest answer asked for (default 4096, the trainer's).",
    )  # fmt: skip
    warm_start: bool = False
    scheduler: SchedulerName = "local"
    max_episode_steps: int | None = Field(default=None, ge=10, le=1_000_000)
    save_every_sec: int = Field(
        default=120, ge=5, le=86_400,
        description="Seconds between checkpoints: a resumed run continues from the last one.",
    )  # fmt: skip
    motif_model: str | None = Field(
        default=None, min_length=1, max_length=4096,
        description="method motif: the reward model `oni motif train` wrote, a path on the "
        "trainer's host (checked to exist for local runs).",
    )  # fmt: skip
    sf_args: dict[str, str | int | float | bool] = Field(
        default_factory=dict, max_length=64,
        description="Sample Factory's own flags, by name: {\"gamma\": 0.995, \"with_wandb\": "
        "true}; validated by its parser at launch, all but those the fields above set.",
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
        if (self.method == "motif") != (self.motif_model is not None):
            # Offline Motif's reward model is trained before RL, by `oni motif train`.
            raise ValueError("motif_model is given with method motif, and only with it")
        modes = METHOD_SPECS[self.method].llm_modes
        if self.llm_mode is not None and self.llm_mode not in modes:
            raise ValueError(f"method {self.method} takes llm_mode {' or '.join(modes)}")
        return self


MAX_TAGS = 32
MAX_QUERY_CHARS = 1000
MAX_CURSOR_CHARS = 1024
# The runs table's sort keys and the type of their values (a cursor carries one). The float
# sorts put a run without the value last in descending order (first in ascending), except
# "eta", read soonest first: a run without one (not running, no FPS yet) comes last in both.
RUN_SORTS: dict[str, type[int | float | str]] = {
    "created": int, "name": str, "status": str, "task": str, "method": str, "env_steps": int,
    "progress": float, "reward_last": float, "reward_best": float, "success_last": float,
    "fps": float, "eta": float,
}  # fmt: skip
if TYPE_CHECKING:  # as TaskName
    RunSort = str
else:
    RunSort = Literal[tuple(RUN_SORTS)]


def encode_cursor(sort: str, order: str, key: int | float | str, run_id: int) -> str:
    """The opaque position after a row: its sort key and id (keyset pagination)."""
    raw = json.dumps([sort, order, key, run_id], separators=(",", ":")).encode()
    return base64.urlsafe_b64encode(raw).decode()


def decode_cursor(cursor: str, sort: str, order: str) -> tuple[int | float | str, int]:
    """The (sort key, id) of a cursor; ValueError when it is not one of this sort and order."""
    try:
        decoded = json.loads(base64.urlsafe_b64decode(cursor.encode("ascii")))
    except (UnicodeEncodeError, binascii.Error, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError("not a cursor returned by this endpoint") from err
    allowed: type[int | float | str] | tuple[type[int | float], ...] = (
        (int, float) if RUN_SORTS[sort] is float else RUN_SORTS[sort]
    )
    if (
        not isinstance(decoded, list)
        or len(decoded) != 4
        or decoded[:2] != [sort, order]
        or not isinstance(decoded[2], allowed)
        or isinstance(decoded[2], bool)
        or type(decoded[3]) is not int
    ):
        raise ValueError(f"not a cursor of sort={sort!r}, order={order!r} from this endpoint")
    return decoded[2], decoded[3]


Tag = Annotated[
    str,
    Field(min_length=1, max_length=64, pattern=r"^[\w.:/+=@-]+$",
          description="Letters, digits and _ . : / + = @ - (no spaces or commas)."),
]  # fmt: skip
Note = Annotated[str, Field(max_length=10_000)]


class GroupPatch(InputModel):
    """``PATCH /api/groups/{id}``: only the fields given change."""

    name: str | None = Field(default=None, min_length=1, max_length=128)
    tags: list[Tag] | None = Field(default=None, max_length=MAX_TAGS)
    note: Note | None = None

    @field_validator("tags")
    @classmethod
    def _distinct(cls, tags: list[str] | None) -> list[str] | None:
        # The order the user gave, once each: a tag typed twice is one tag.
        return None if tags is None else list(dict.fromkeys(tags))


class RunPatch(GroupPatch):
    """``PATCH /api/runs/{id}``: rename, tag, annotate, archive (true) or bring back (false)."""

    archived: bool | None = None


class RunListQuery(InputModel):
    """``GET /api/runs``: the filters compose (AND); keyset pages like the captions'."""

    q: str | None = Field(
        default=None, max_length=MAX_QUERY_CHARS,
        description="Search terms, all must match: a bare word is in the name or is a tag "
        "(the run's or its seed group's); name:, tag:, task:, method:, status:, prompt:, "
        "model:, group:, seed: a field; "
        "key=value, key!=value, key>0.1 (>=, <, <=) a config field (e.g. beta>0.1, "
        "preset=small); quote values with spaces: name:\"my run\".",
    )  # fmt: skip
    status: list[RunStatus] | None = None
    group_id: int | None = Field(default=None, ge=1, le=SQL_INT_MAX)
    task: str | None = Field(default=None, max_length=64)
    method: str | None = Field(default=None, max_length=64)
    tag: list[Tag] | None = Field(default=None, max_length=MAX_TAGS)
    archived: Literal["hide", "include", "only"] = Field(
        default="hide", description="Archived runs are hidden unless asked for."
    )
    sort: RunSort = "created"
    order: Literal["asc", "desc"] = "desc"  # before cursor: its validator reads both
    cursor: str | None = Field(default=None, max_length=MAX_CURSOR_CHARS)
    limit: int = Field(default=100, ge=1, le=1000)

    @field_validator("cursor")
    @classmethod
    def _cursor_decodes(cls, cursor: str | None, info: ValidationInfo) -> str | None:
        if cursor is not None:
            decode_cursor(cursor, info.data.get("sort", "created"), info.data.get("order", "desc"))
        return cursor


class GroupListQuery(InputModel):
    """``GET /api/groups``: newest first; ``q`` is in the name or is a tag."""

    q: str | None = Field(default=None, min_length=1, max_length=256)
    cursor: str | None = Field(default=None, max_length=MAX_CURSOR_CHARS)
    limit: int = Field(default=100, ge=1, le=1000)

    @field_validator("cursor")
    @classmethod
    def _cursor_decodes(cls, cursor: str | None) -> str | None:
        if cursor is not None:
            decode_cursor(cursor, "created", "desc")
        return cursor


class SummaryValue(Schema):
    last: float = Field(description="The value at the largest env step reported.")
    step: int = Field(description="That env step.")
    best: float = Field(description="The largest value reported.")


class RunOut(Schema):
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
    tags: list[str]
    note: str
    archived_at: datetime | None
    summary: dict[str, SummaryValue] = Field(
        description="Per headline metric (reward, success, fps): last, its step, best."
    )
    labels: int = Field(
        default=0, description="LLM labels this run stored that parsed (of captions or pairs)."
    )
    label_failures: int = Field(
        default=0, description="LLM answers this run stored that gave no label (parse failures)."
    )
    last_label_at: datetime | None = Field(
        default=None, description="When the newest of those answers was made."
    )
    fps: float | None = None  # the newest reported training speed
    group_tags: list[str] = Field(
        default_factory=list, description="The seed group's tags (a tag search matches them too)."
    )


class RunPage(Schema):
    items: list[RunOut]
    next_cursor: str | None


class RunDeleted(Schema):
    run_id: int
    rows: dict[str, int] = Field(description="Rows deleted, per table.")
    labels_kept: int = Field(
        description="LLM labels (and pair labels) the run made: kept, they belong to the caption, "
        "prompt version and model; their run is now empty."
    )
    group_deleted: bool = Field(description="The run was its seed group's last run.")
    files: Literal["deleted", "kept", "none"]
    run_dir: str | None = Field(description="The run directory, deleted or left on disk.")


class RunDetail(RunOut):
    script: str | None = Field(description="The Slurm batch script, for Slurm runs.")


class RunGroupOut(Schema):
    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    config: dict[str, Any]
    created_at: datetime
    tags: list[str]
    note: str
    run_ids: list[int]
    statuses: dict[str, int] = Field(description="How many of its runs are in each status.")


class RunGroupPage(Schema):
    items: list[RunGroupOut]
    next_cursor: str | None


class RunsLaunched(Schema):
    group: RunGroupOut
    runs: list[RunOut]


class EventOut(Schema):
    model_config = ConfigDict(from_attributes=True)

    id: int
    run_id: int | None
    kind: str
    message: str
    payload: dict[str, Any]
    created_at: datetime


class LogTail(Schema):
    run_id: int
    path: str | None
    lines: list[str]
    truncated: bool = Field(description="True when the log holds more lines than returned.")
