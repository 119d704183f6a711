"""Key-level NLE: the raw game that the macro wrapper drives.

Every action of this env is a raw key code (0-255), and NLE answers nothing on its own while the
game runs (``allow_all_modes`` / ``allow_all_yn_questions``): prompts, menus and ``--More--``
pages are left to :class:`trainer.envs.macros.MacroWrapper`, which can then keep every message.

Only after game over does NLE 1.0.0 still click through ``--More--`` itself (``NLE.step`` calls
``_perform_known_steps`` when ``program_state.gameover`` is set); those pages hold the death
messages ("You die...", "You fry to a crisp!"), so this class records them and returns them in
``info["skipped_messages"]``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
from nle import nethack
from nle.env.base import NLE

from oni_core.clocks import DEFAULT_CLOCK
from trainer.envs.captions import decode_caption
from trainer.envs.clock import use_clock

# The policy sees the terminal as the authors' policy did (tty_*, blstats, message); glyphs feed
# the episode stats. The base env also needs misc = (in_yn_function, in_getlin, xwaitforspace),
# and tty_chars shows "--More--", which tells message pages from menus.
POLICY_KEYS: tuple[str, ...] = (
    "glyphs", "tty_chars", "tty_colors", "tty_cursor", "blstats", "message"
)  # fmt: skip
CONTROL_KEYS: tuple[str, ...] = ("misc",)

ALL_KEYS: tuple[int, ...] = tuple(range(256))
SPACE = ord(" ")
ESC = nethack.C("[")

# NLE counts raw keys against max_episode_steps; episode length is counted in agent steps by
# the outer TimeLimit instead, so the raw limit is effectively off.
_NO_RAW_LIMIT = sys.maxsize
# Bounds the post-game-over click-through: NLE's own loop has none.
_MAX_GAME_OVER_KEYS = 1000

_SEED_HIGH = 2**63 - 1  # NLE's seeds are C longs


class KeyNLE(NLE):
    """NLE with raw key actions, no automatic answers, game-over pages kept, and seeding.

    Seeding: ``reset(seed=s)`` restarts a private RNG from ``s``; every reset then draws the
    NetHack (core, disp) seeds from it and disables NetHack's anti-TAS reseeding, so a seeded
    sequence of episodes (with the same actions) is reproducible and episodes differ from each
    other. NLE's own ``set_initial_seeds`` only lasts one reset, hence the per-reset draw. The
    seeds used are returned in the reset info as ``nethack_seeds``.

    ``clock`` is the date NetHack reads (trainer/envs/clock.py): a fixed day by default, so a seed
    is the same game on every day; it is the process's, so the last env made sets it for all.

    ``kwargs`` go to ``NLE`` (character, wizard, ttyrec options); the observation keys, actions,
    answer modes and raw step limit are fixed because the macro wrapper relies on them.
    """

    def __init__(self, seed: int | None = None, clock: str = DEFAULT_CLOCK, **kwargs: Any) -> None:
        use_clock(clock)  # before NLE starts its NetHack
        super().__init__(
            observation_keys=POLICY_KEYS + CONTROL_KEYS,
            actions=ALL_KEYS,
            allow_all_yn_questions=True,
            allow_all_modes=True,
            max_episode_steps=_NO_RAW_LIMIT,
            **kwargs,
        )
        self._seed_rng = np.random.default_rng(seed)
        self._nethack_seeds: tuple[int, int] = (0, 0)
        self._skipped: list[str] = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if seed is not None:
            self._seed_rng = np.random.default_rng(seed)
        core, disp = (int(s) for s in self._seed_rng.integers(0, _SEED_HIGH, size=2))
        self._nethack_seeds = (core, disp)
        self.seed(core, disp, reseed=False)
        # seed=None below: NLE retries a failed game start by calling reset() again with the
        # same arguments, which must draw new NetHack seeds rather than replay the failure.
        obs, info = super().reset(seed=None, options=options)
        info["nethack_seeds"] = self._nethack_seeds
        return obs, info

    def step(self, action: int) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._skipped = []
        obs, reward, done, truncated, info = super().step(action)
        info["skipped_messages"] = self._skipped
        if done:
            info["death_reason"] = self._death_reason()
        return obs, reward, done, truncated, info

    def _death_reason(self) -> str | None:
        """The ``death=`` field of the game's xlogfile line (NetHack appends one per game)."""
        # Where NLE 1.0.0 (pinned) has NetHack write it: its temporary hack dir, or beside the
        # ttyrecs as nle.<pid>.xlogfile when a savedir is given.
        if self.savedir:
            path = Path(self.savedir) / f"nle.{os.getpid()}.xlogfile"
        else:
            path = Path(self.nethack._vardir) / "xlogfile"
        try:
            with path.open("rb") as f:
                f.seek(max(0, path.stat().st_size - 4096))
                last = f.read().decode(errors="replace").rstrip("\n").rsplit("\n", 1)[-1]
        except OSError:
            return None
        fields = dict(field.split("=", 1) for field in last.split("\t") if "=" in field)
        return fields.get("death") or None

    def _perform_known_steps(
        self, observation: tuple[np.ndarray, ...], done: bool, exceptions: bool = True
    ) -> tuple[tuple[np.ndarray, ...], bool]:
        # Overrides NLE 1.0.0's private hook (pinned version), which drops the text of every
        # page it skips. Same answers as NLE (SPACE for pages, ESC for questions and text
        # input), but the page text is kept and the loop is bounded.
        del exceptions  # only reached after game over, where nothing is left to the agent
        for _ in range(_MAX_GAME_OVER_KEYS):
            if done:
                break
            internal = observation[self._internal_index]
            in_yn_function, in_getlin, waiting_for_space = internal[1], internal[2], internal[3]
            if waiting_for_space:
                caption = decode_caption(observation[self._message_index])
                if caption:
                    self._skipped.append(caption)
                key = SPACE
            elif in_yn_function or in_getlin:
                key = ESC
            else:
                break
            observation, done = self.nethack.step(key)
        return observation, done
