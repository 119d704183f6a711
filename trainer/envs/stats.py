"""Game-progress statistics of an episode (the paper's reward-free metrics and a few more).

Fields of ``info["episode_stats"]`` (given on the step that terminates or truncates):

* ``experience_level``, ``dungeon_level`` (depth, ``NLE_BL_DEPTH``), ``gold``, ``score``: the
  values of the last in-game observation (after game over NLE zeroes blstats, so the terminal
  observation itself is not used);
* ``max_dungeon_level``: deepest depth of the episode;
* ``scout``: map squares seen, the authors' measure (reference notes §3.3, ``get_scout_score``):
  for each level visited, keyed by (dungeon branch, level in branch) so that two levels at the
  same depth (the Mines and the main dungeon) stay apart, the number of squares of its
  ``glyphs`` map that are not blank stone (``nethack.GLYPH_CMAP_OFF``, cmap 0 ``S_stone``, what
  an unexplored square shows) in the last in-game observation on that level; summed over the
  levels. Only the current level is counted at each step (one numpy comparison);
* ``squares_visited``: number of distinct map squares the hero stood on, keyed by
  (dungeon branch, level in branch, x, y);
* ``kills``: monsters the hero killed, counted as occurrences of "You kill" / "You destroy" (the
  latter is NetHack's verb for undead and golems, "You kill it!" for unseen monsters) in every
  caption of the episode, ``--More--`` pages included. A heuristic: kills by pets, traps or
  spells that do not print these words are missed;
* ``gold_pickups``: gold piles the hero picked up, counted as autopickup's "$ - N gold pieces."
  lines the same way: the event the scripted labels reward, where ``gold`` is how much;
* ``episode_length``: agent steps; ``success``: the task's success flag (0/1);
* ``death``: 1 if the game itself ended (in practice death: leaving the dungeon is declined by
  the macros), 0 if the episode was truncated or the task succeeded.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from nle import nethack

from trainer.behaviours import GOLD_PICKUP, KILL

_KILL = re.compile(KILL)
_GOLD_PICKUP = re.compile(GOLD_PICKUP)

STAT_FIELDS: tuple[str, ...] = (
    "experience_level",
    "dungeon_level",
    "max_dungeon_level",
    "gold",
    "score",
    "scout",
    "squares_visited",
    "kills",
    "gold_pickups",
    "episode_length",
    "success",
    "death",
)


def count_kills(captions: Iterable[str]) -> int:
    return sum(len(_KILL.findall(caption)) for caption in captions)


def count_gold_pickups(captions: Iterable[str]) -> int:
    return sum(len(_GOLD_PICKUP.findall(caption)) for caption in captions)


class EpisodeStats:
    """Accumulates the statistics of one episode from its observations and captions."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._blstats: np.ndarray | None = None
        self._squares: set[tuple[int, int, int, int]] = set()
        self._seen: dict[tuple[int, int], int] = {}  # (dnum, dlevel) -> non-stone squares
        self._max_depth = 0
        self._kills = 0
        self._gold_pickups = 0
        self._steps = 0

    def observe(
        self, blstats: np.ndarray, glyphs: np.ndarray, captions: Sequence[str], in_game: bool
    ) -> None:
        """Take in one observation (reset or step) and the captions that came with it."""
        self._kills += count_kills(captions)
        self._gold_pickups += count_gold_pickups(captions)
        if not in_game:
            return
        self._blstats = blstats.copy()
        depth = int(blstats[nethack.NLE_BL_DEPTH])
        self._max_depth = max(self._max_depth, depth)
        level = (int(blstats[nethack.NLE_BL_DNUM]), int(blstats[nethack.NLE_BL_DLEVEL]))
        self._seen[level] = int(np.count_nonzero(glyphs != nethack.GLYPH_CMAP_OFF))
        self._squares.add((*level, int(blstats[nethack.NLE_BL_X]), int(blstats[nethack.NLE_BL_Y])))

    def count_step(self) -> None:
        self._steps += 1

    def summary(self, success: bool, death: bool) -> dict[str, float]:
        bl = self._blstats if self._blstats is not None else np.zeros(nethack.BLSTATS_SHAPE)
        return {
            "experience_level": float(bl[nethack.NLE_BL_XP]),
            "dungeon_level": float(bl[nethack.NLE_BL_DEPTH]),
            "max_dungeon_level": float(self._max_depth),
            "gold": float(bl[nethack.NLE_BL_GOLD]),
            "score": float(bl[nethack.NLE_BL_SCORE]),
            "scout": float(sum(self._seen.values())),
            "squares_visited": float(len(self._squares)),
            "kills": float(self._kills),
            "gold_pickups": float(self._gold_pickups),
            "episode_length": float(self._steps),
            "success": float(success),
            "death": float(death),
        }


class EpisodeStatsWrapper(gym.Wrapper):
    """Puts :meth:`EpisodeStats.summary` in ``info["episode_stats"]`` when an episode ends.

    Must sit outside the TimeLimit so that truncated episodes report too. Reads
    ``obs["blstats"]``, ``obs["glyphs"]``, ``info["captions"]`` and ``info["success"]``. The
    glyphs come with :class:`~trainer.envs.macros.MacroWrapper`'s observation; Sample Factory's
    wrapper (``trainer.sf_env``) drops them, so they never reach the learner.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.stats = EpisodeStats()

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.stats.reset()
        self.stats.observe(obs["blstats"], obs["glyphs"], info["captions"], in_game=True)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        success = bool(info.get("success", False))
        # A terminated, unsuccessful step is game over: its blstats are zeroed.
        game_over = terminated and not success
        self.stats.count_step()
        self.stats.observe(obs["blstats"], obs["glyphs"], info["captions"], in_game=not game_over)
        if terminated or truncated:
            info["episode_stats"] = self.stats.summary(success=success, death=game_over)
        return obs, reward, terminated, truncated, info
