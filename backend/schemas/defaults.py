"""GET /api/defaults: what a launch form offers and the paper's defaults, from one place."""

from pydantic import Field

from backend.schemas.common import Schema
from backend.schemas.runs import SchedulerName


class Defaults(Schema):
    tasks: list[str]
    methods: list[str] = Field(description="Methods a launch may name (motif with motif_model).")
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
    eta: float
    nu_quantile: float
    steps: int
    seeds: list[int]
    task: str
    method: str
    preset: str
    goal: str
