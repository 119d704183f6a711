"""The launch form's choices and defaults, read from the code that enforces them (RunCreate, the
task, method and preset registries, the launchable trainer options), so the dashboard never keeps
its own copy."""

from typing import Any, get_args

from fastapi import APIRouter

from backend.api.deps import SettingsDep
from backend.schemas.defaults import Defaults, LaunchOption, MethodOut
from backend.schemas.runs import LLMMode, RunCreate, SchedulerName
from backend.services.llm_check import default_mode, probe_own_server
from backend.services.runs import llm_engine_of
from oni_core.presets import PRESETS
from oni_core.tasks import TASKS
from trainer.methods import LAUNCH_OPTIONS, LAUNCHABLE_METHODS, METHOD_SPECS, paper_beta
from trainer.options import Option

router = APIRouter(tags=["runs"])


def _default(field: str) -> Any:
    return RunCreate.model_fields[field].default


def _option(option: Option) -> LaunchOption:
    return LaunchOption(
        name=option.name,
        type=option.type.__name__,  # type: ignore[arg-type]  # LAUNCH_OPTIONS: float, int, bool, str
        default=option.default,
        title=option.title or option.name,
        help=option.help,
        choices=list(option.choices) if option.choices else None,
        ge=option.ge,
        gt=option.gt,
        le=option.le,
        lt=option.lt,
        methods=[m for m in LAUNCHABLE_METHODS if option.name in METHOD_SPECS[m].reads],
    )


def _method(name: str) -> MethodOut:
    spec = METHOD_SPECS[name]
    return MethodOut(
        name=name, feedback=spec.feedback, prompt_kind=spec.prompt,
        llm_modes=list(spec.llm_modes), options=list(spec.reads),
    )  # fmt: skip


@router.get("/defaults", response_model=Defaults)
def defaults(settings: SettingsDep) -> Defaults:
    server = probe_own_server(settings)
    engine = server.engine if server is not None else None
    mode, why = default_mode(engine or llm_engine_of(RunCreate(), settings.llm_url, settings))
    return Defaults(
        tasks=list(TASKS),
        methods=list(LAUNCHABLE_METHODS),
        method_specs={m: _method(m) for m in LAUNCHABLE_METHODS},
        options=[_option(o) for o in LAUNCH_OPTIONS],
        presets=list(PRESETS),
        schedulers=list(get_args(SchedulerName)),
        llm_modes=list(get_args(LLMMode)),
        llm_mode=mode,
        llm_mode_why=why,
        paper_beta={m: {t: paper_beta(m, t) for t in TASKS} for m in LAUNCHABLE_METHODS},
        paper_beta_reward_free={
            m: paper_beta(m, "score", ext_coeff=0.0) for m in LAUNCHABLE_METHODS
        },
        ext_coeff={t: spec.ext_coeff for t, spec in TASKS.items()},
        steps=_default("steps"),
        seeds=_default("seeds"),
        task=_default("task"),
        method=_default("method"),
        preset=_default("preset"),
        goal=_default("goal"),
    )
