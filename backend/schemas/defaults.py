"""GET /api/defaults: what a launch form offers and the paper's defaults, from one place."""

from typing import Literal

from pydantic import Field

from backend.schemas.common import PromptKind, Schema
from backend.schemas.runs import SchedulerName


class LaunchOption(Schema):
    """A trainer option a launch may set per run, as trainer/methods.py declares it: the form
    renders a field of it for the methods that read it, and RunCreate validates with its bounds."""

    name: str = Field(description="Its RunCreate field (and the trainer's cfg.oni_<name>).")
    type: Literal["float", "int", "bool", "str"]
    default: float | int | bool | str | None = Field(
        description="The trainer's default (None: the trainer decides, see help)."
    )
    title: str = Field(description="The form's label.")
    help: str
    choices: list[str] | None = None
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    methods: list[str] = Field(description="The methods whose runs read it.")


class MethodOut(Schema):
    """A reward method's registry entry (trainer/methods.py), as the launch form needs it."""

    name: str
    feedback: Literal["labels", "pairs"] | None = Field(
        description="What it needs from the LLM during RL (None: nothing)."
    )
    prompt_kind: PromptKind = Field(description="The kind of prompt version its runs pin.")
    llm_modes: list[str] = Field(description="The annotation modes its labels allow.")
    options: list[str] = Field(description="The launch options it reads, by name.")


class Defaults(Schema):
    tasks: list[str]
    methods: list[str] = Field(description="Methods a launch may name (motif with motif_model).")
    method_specs: dict[str, MethodOut] = Field(description="Those methods' registry entries.")
    options: list[LaunchOption] = Field(
        description="The trainer options a launch may set per run, in the form's order."
    )
    presets: list[str]
    schedulers: list[SchedulerName]
    llm_modes: list[str]
    llm_mode: str = Field(description="The mode a run on the backend's LLM server gets by default.")
    llm_mode_why: str = Field(description="Why that mode, for the form to say beside the field.")
    paper_beta: dict[str, dict[str, float]] = Field(
        description="β per method, then per task (paper appendix A)."
    )
    paper_beta_reward_free: dict[str, float] = Field(
        description="β per method for a reward-free run (Score with ext_coeff 0): the sparse "
        "tasks' (paper appendix A)."
    )
    ext_coeff: dict[str, float] = Field(
        description="Extrinsic coefficient per task (0 for a reward-free run)."
    )
    steps: int
    seeds: list[int]
    task: str
    method: str
    preset: str
    goal: str
