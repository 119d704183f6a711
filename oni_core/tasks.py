"""The paper's tasks as data: each task's reward kind, extrinsic coefficient and target. The
backend validates names and fills in coefficients from this without loading NLE; the env's
reward wrapper (trainer/envs/tasks.py) reads the same specs."""

from __future__ import annotations

import dataclasses
import enum


class RewardKind(enum.StrEnum):
    SCORE = "score"
    STAIRCASE = "staircase"
    ORACLE = "oracle"


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    name: str
    reward_kind: RewardKind
    # Multiplies the env reward in the learner's combiner (paper appendix: 0.1 / 10).
    ext_coeff: float
    # Dungeon depth K that ends a staircase task; None for the others.
    target_depth: int | None = None
    success_reward: float = 50.0
    # Added when a step leaves the game clock unchanged (NLE NetHackScore's "constant" mode).
    frozen_step_penalty: float = 0.0


TASKS: dict[str, TaskSpec] = {
    spec.name: spec
    for spec in (
        TaskSpec("score", RewardKind.SCORE, ext_coeff=0.1, frozen_step_penalty=-0.01),
        TaskSpec("oracle", RewardKind.ORACLE, ext_coeff=10.0),
        TaskSpec("staircase_lvl3", RewardKind.STAIRCASE, ext_coeff=10.0, target_depth=3),
        TaskSpec("staircase_lvl4", RewardKind.STAIRCASE, ext_coeff=10.0, target_depth=4),
    )
}


def get_task(name: str, ext_coeff: float | None = None) -> TaskSpec:
    """The registered task ``name``, optionally with another extrinsic coefficient."""
    try:
        spec = TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; known: {sorted(TASKS)}") from None
    return spec if ext_coeff is None else dataclasses.replace(spec, ext_coeff=ext_coeff)
