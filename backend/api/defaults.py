"""The launch form's choices and defaults, read from the code that enforces them (RunCreate, the
task, method and preset registries, PAPER_BETA), so the dashboard never keeps its own copy."""

from typing import Any, get_args

from fastapi import APIRouter

from backend.api.deps import SettingsDep
from backend.schemas.defaults import Defaults
from backend.schemas.runs import LLMMode, RunCreate, SchedulerName
from backend.services.llm_check import default_mode, probe_own_server
from backend.services.runs import llm_engine_of
from trainer.methods import METHODS, paper_beta
from trainer.policy.presets import PRESETS
from trainer.task_specs import TASKS

router = APIRouter(tags=["runs"])


def _default(field: str) -> Any:
    return RunCreate.model_fields[field].default


@router.get("/defaults", response_model=Defaults)
def defaults(settings: SettingsDep) -> Defaults:
    server = probe_own_server(settings)
    engine = server.engine if server is not None else None
    mode, why = default_mode(engine or llm_engine_of(RunCreate(), settings.llm_url, settings))
    return Defaults(
        tasks=list(TASKS),
        methods=list(METHODS),
        presets=list(PRESETS),
        schedulers=list(get_args(SchedulerName)),
        llm_modes=list(get_args(LLMMode)),
        llm_mode=mode,
        llm_mode_why=why,
        paper_beta={m: {t: paper_beta(m, t) for t in TASKS} for m in METHODS},
        paper_beta_reward_free={m: paper_beta(m, "score", ext_coeff=0.0) for m in METHODS},
        ext_coeff={t: spec.ext_coeff for t, spec in TASKS.items()},
        eta=_default("eta"),
        nu_quantile=_default("nu_quantile"),
        steps=_default("steps"),
        seeds=_default("seeds"),
        task=_default("task"),
        method=_default("method"),
        preset=_default("preset"),
        goal=_default("goal"),
    )
