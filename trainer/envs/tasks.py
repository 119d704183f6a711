"""The paper's tasks: Score, Oracle, StaircaseLvl3, StaircaseLvl4 (and reward-free).

Rewards here are the raw task rewards; the extrinsic scaling of the paper's appendix (0.1 for
Score, 10 for the sparse tasks) is carried by :attr:`TaskSpec.ext_coeff` and applied by the
reward combiner. The reward-free setting is Score with ``ext_coeff=0``:
``get_task("score", ext_coeff=0.0)``.

How this relates to nle 1.0.0's ``nle.env.tasks``:

* Score: ``NetHackScore`` pays the score delta plus -0.01 on "frozen" steps (game time did not
  advance). Same here, but measured over a whole macro step instead of over every key.
* Staircase: NLE's ``NetHackStaircase`` succeeds on standing on a down staircase of level 1
  (``internal[4]``); it has no level target. The paper's StaircaseLvlK pays 50 for *arriving* on
  dungeon level K by the stairs and ends the episode (success). Arrival by stairs is recognised
  by the message "You descend the stairs." that this NetHack build prints (it sits on a
  ``--More--`` page before the new level is drawn, so it is only seen thanks to the kept
  pages). Falling through a trap door or hole does not count. The level is the depth
  (``NLE_BL_DEPTH``, what the status line shows as Dlvl), so the Gnomish Mines count by depth.
* Oracle: as ``NetHackOracle`` (Oracle glyph in the 8-neighbourhood ends the episode with
  success), paying 50 instead of 1, and with the neighbourhood clipped at the map edge (NLE's
  slice ``y - 1 : y + 2`` is empty at ``y == 0``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from nle import nethack

from oni_core.tasks import RewardKind, TaskSpec


def _find_oracle_glyph() -> int:
    for glyph in range(nethack.GLYPH_MON_OFF, nethack.GLYPH_PET_OFF):
        if nethack.permonst(nethack.glyph_to_mon(glyph)).mname == "Oracle":
            return glyph
    raise RuntimeError("NLE has no Oracle monster glyph")


ORACLE_GLYPH: int = _find_oracle_glyph()
DESCEND_MESSAGE = "You descend the stairs."


def descended_stairs(captions: Sequence[str]) -> bool:
    return any(DESCEND_MESSAGE in caption for caption in captions)


def staircase_success(prev_depth: int, depth: int, target_depth: int, by_stairs: bool) -> bool:
    """Did this step arrive on dungeon depth ``target_depth`` (or deeper) by the stairs?

    Only a step from above the target counts, so the reward is paid once per arrival.
    """
    return by_stairs and prev_depth < target_depth <= depth


def oracle_adjacent(glyphs: np.ndarray, x: int, y: int, oracle_glyph: int = ORACLE_GLYPH) -> bool:
    """Is the Oracle on one of the (up to 8) squares around map position (x, y)?"""
    rows, cols = glyphs.shape
    window = glyphs[max(y - 1, 0) : min(y + 2, rows), max(x - 1, 0) : min(x + 2, cols)]
    return bool((window == oracle_glyph).any())


def score_reward(
    score_delta: float, prev_time: int, time: int, frozen_step_penalty: float
) -> float:
    """Score change, plus the penalty when the game clock did not move."""
    return score_delta + (frozen_step_penalty if time == prev_time else 0.0)


class TaskRewardWrapper(gym.Wrapper):
    """Replaces the env reward (score change) by the task's reward; ends sparse tasks on success.

    Expects the MacroWrapper's reward (score change of the step) and ``info["captions"]``.
    Adds ``info["success"]`` (bool) and ``info["task"]`` (the task name) on every step.
    """

    def __init__(self, env: gym.Env, spec: TaskSpec) -> None:
        super().__init__(env)
        self.task_spec = spec
        self._prev_blstats = np.zeros(nethack.BLSTATS_SHAPE, dtype=np.int64)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._prev_blstats = obs["blstats"].copy()
        info["success"] = False
        info["task"] = self.task_spec.name
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, score_delta, terminated, truncated, info = self.env.step(action)
        spec, prev, now = self.task_spec, self._prev_blstats, obs["blstats"]
        # After game over NLE zeroes blstats: no clock, depth or position to judge.
        in_game = not terminated
        success = False
        if spec.reward_kind is RewardKind.SCORE:
            time_now = int(now[nethack.NLE_BL_TIME]) if in_game else -1
            reward = score_reward(
                float(score_delta),
                int(prev[nethack.NLE_BL_TIME]),
                time_now,
                spec.frozen_step_penalty,
            )
        elif spec.reward_kind is RewardKind.STAIRCASE:
            assert spec.target_depth is not None
            success = in_game and staircase_success(
                int(prev[nethack.NLE_BL_DEPTH]),
                int(now[nethack.NLE_BL_DEPTH]),
                spec.target_depth,
                descended_stairs(info["captions"]),
            )
            reward = spec.success_reward if success else 0.0
        else:
            success = in_game and oracle_adjacent(
                obs["glyphs"], int(now[nethack.NLE_BL_X]), int(now[nethack.NLE_BL_Y])
            )
            reward = spec.success_reward if success else 0.0
        self._prev_blstats = now.copy()
        info["success"] = success
        info["task"] = spec.name
        return obs, reward, terminated or success, truncated, info
