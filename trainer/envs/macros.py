"""Macros: one policy action becomes as many key presses as the game needs to be ready again.

The paper uses the settings of MaestroMotif (macros for eating, quaffing, enhancing skills and
casting spells). :class:`MacroWrapper` implements them on top of :class:`~trainer.envs.base.KeyNLE`:

* ``--More--`` pages are dismissed with SPACE, and each page's text is kept as a caption
  (NLE's own auto-skip, and the reference code, drop them);
* "What do you want to eat/drink? [fg or ?*]" waits for the agent, as in the authors' env
  (reference notes §3.3 (a)): its ``y`` (compass NW) picks the first offered letter, any other
  key is SPACE, which cancels;
* every other single-character question (yes/no questions, "In what direction?", item prompts)
  is answered the authors' way (reference notes §3.3 (d)): ESC, unless its message contains one
  of :data:`LEFT_TO_AGENT` (NLE 1.0.0's ``SKIP_EXCEPTIONS`` "eat", "attack", "direction?",
  "pray", plus the authors' "drink"), matched as NLE matches them: case-sensitive, anywhere in
  the message line. Those questions wait for the agent, whose next key answers them as typed:
  compass ``y``/``Y`` is yes, ``n``/``N`` no, MORE (Enter) the default, a compass key a
  direction; keys that answer nothing leave the game at the question. So praying, attacking a
  peaceful, eating a corpse off the floor or eating on after "Continue eating?" are the
  agent's choice, while "Drink from the fountain?" (capital D), "Still climb?" or "Really quit?"
  are declined;
* all text input (``getlin``) gets ESC, as in NLE;
* menus: CAST picks the first spell (``a``), PICKUP takes the first item of a pile (``a``,
  Enter), any other menu is closed with ESC;
* "You feel more confident in your ... skills" triggers ``#enhance`` on the first skill.
"""

from __future__ import annotations

import logging
import re
from typing import Any

import gymnasium as gym
import numpy as np
from nle import nethack
from nle.env.base import SKIP_EXCEPTIONS

from trainer.envs.actions import EXTENDED_ACTIONS
from trainer.envs.base import ESC, POLICY_KEYS, SPACE, KeyNLE
from trainer.envs.captions import decode_caption, messages_before_prompt

logger = logging.getLogger(__name__)

ENHANCE_TRIGGER = "You feel more confident in your"
# Questions whose message contains one of these are left to the agent (the authors' list: NLE's
# defaults for allow_all_yn_questions=False, plus "drink"); every other one gets ESC.
LEFT_TO_AGENT: tuple[str, ...] = (*(word.decode() for word in SKIP_EXCEPTIONS), "drink")
MAX_KEYS_PER_STEP = 64

_ITEM_PROMPT = re.compile(r"What do you want to (?:eat|drink)\? \[([^\]]*)\]")
_MORE = b"--More--"
_PICK_SKILL = b"Pick a skill to advance"
_ENTER = ord("\r")
_YES = ord("y")
_FIRST = ord("a")

# Menus that a policy action opens on purpose and how the macro fills them in.
_MENU_KEYS: dict[int, tuple[int, ...]] = {
    int(nethack.Command.CAST): (_FIRST,),
    int(nethack.Command.PICKUP): (_FIRST, _ENTER),
}


def answer_prompt(prompt: str) -> int | None:
    """The key answering a single-character question, or None to leave it to the agent.

    ``prompt`` is the whole message line of the question, earlier messages included: NLE and the
    reference code look for :data:`LEFT_TO_AGENT` in all of it.
    """
    if any(word in prompt for word in LEFT_TO_AGENT):
        return None
    return ESC


def item_prompt_key(prompt: str, key: int) -> int:
    """The key sent for the agent's ``key`` while ``prompt`` is the game's open question.

    At "What do you want to eat/drink? [...]" (reference notes §3.3 (a)) the agent's ``y`` is the
    first offered letter and any other key SPACE; elsewhere the key goes through unchanged.
    """
    item = _ITEM_PROMPT.search(prompt)
    if not item:
        return key
    # "[fg or ?*]" lists letters, maybe as ranges ("a-cf"); "?*" only open menus.
    offered = item.group(1).split(" or ", 1)[0]
    letter = next((ch for ch in offered if ch.isascii() and ch.isalpha()), None)
    return ord(letter) if key == _YES and letter else SPACE


class MacroWrapper(gym.Wrapper):
    """Extended action set (:data:`EXTENDED_ACTIONS`) with the macros of the module docstring.

    Observations keep only :data:`POLICY_KEYS` (copied: NLE reuses its buffers). The reward is
    NLE's score change summed over all keys of the step. ``info["captions"]`` lists every
    message of the step in order: pages and messages shown with an auto-answered question
    first, the caption of the final ``obs["message"]`` (possibly "") last.
    ``info["macro_keys"]`` is the number of keys sent; ``info["death_reason"]`` is KeyNLE's, on
    the step the game ended.
    """

    def __init__(self, env: gym.Env, max_keys_per_step: int = MAX_KEYS_PER_STEP) -> None:
        if not isinstance(env.unwrapped, KeyNLE):
            raise TypeError("MacroWrapper drives raw keys and needs a KeyNLE underneath")
        super().__init__(env)
        self.action_space = gym.spaces.Discrete(len(EXTENDED_ACTIONS))
        assert isinstance(env.observation_space, gym.spaces.Dict)  # KeyNLE's: NLE's Dict space
        self.observation_space = gym.spaces.Dict(
            {key: env.observation_space[key] for key in POLICY_KEYS}
        )
        self._max_keys = max_keys_per_step
        self._obs: dict[str, np.ndarray] = {}
        self._message = ""  # caption of self._obs["message"], decoded once per key
        self._begin_step()

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self._obs, info = self.env.reset(**kwargs)
        self._message = decode_caption(self._obs["message"])
        self._begin_step()
        self._resolve()
        info["captions"] = self._end_captions()
        return self._policy_obs(), info

    def step(
        self, action: int | np.integer
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        key = EXTENDED_ACTIONS[int(action)]
        if self._obs["misc"][0]:  # in_yn_function: the agent answers the open question
            key = item_prompt_key(self._message, key)
        self._begin_step()
        self._menu_keys = list(_MENU_KEYS.get(key, ()))
        self._press(key)
        self._resolve()
        if self._wants_enhance():
            self._enhance()
        info = {"captions": self._end_captions(), "macro_keys": self._keys}
        if self._death_reason is not None:
            info["death_reason"] = self._death_reason
        return self._policy_obs(), self._reward, self._terminated, self._truncated, info

    def _begin_step(self) -> None:
        self._captions: list[str] = []
        self._reward = 0.0
        self._terminated = False
        self._truncated = False
        self._keys = 0
        self._death_reason: str | None = None
        self._menu_keys = []
        self._in_menu = False

    def _press(self, key: int) -> None:
        self._obs, reward, done, truncated, info = self.env.step(key)
        self._reward += float(reward)
        self._terminated = self._terminated or done
        self._truncated = self._truncated or truncated
        self._keys += 1
        self._captions.extend(info["skipped_messages"])
        self._death_reason = info.get("death_reason", self._death_reason)
        self._message = decode_caption(self._obs["message"])

    def _resolve(self) -> None:
        """Press keys until the game waits for a command (or a direction) from the agent."""
        while not (self._terminated or self._truncated):
            if self._keys >= self._max_keys:
                logger.warning("macro gave up after %d keys in one step", self._keys)
                return
            key = self._next_key()
            if key is None:
                return
            self._press(key)

    def _next_key(self) -> int | None:
        in_yn_function, in_getlin, waiting_for_space = self._obs["misc"]
        message = self._message
        if in_getlin:
            return ESC
        if in_yn_function:
            key = answer_prompt(message)
            if key is not None:
                self._record(messages_before_prompt(message))
            return key
        if not waiting_for_space:
            return None
        if _MORE in self._obs["tty_chars"].tobytes():
            self._in_menu = False
            self._record(message)
            return SPACE
        if not self._in_menu:
            # A menu may sit beside a message; record it once, not at every key in the menu.
            self._record(message)
            self._in_menu = True
        return self._menu_keys.pop(0) if self._menu_keys else ESC

    def _record(self, caption: str) -> None:
        if caption:
            self._captions.append(caption)

    def _wants_enhance(self) -> bool:
        if self._terminated or self._truncated or self._obs["misc"].any():
            return False  # only when the game waits for a plain command
        return any(ENHANCE_TRIGGER in c for c in (*self._captions, self._message))

    def _enhance(self) -> None:
        self._record(self._message)
        self._press(int(nethack.Command.ENHANCE))
        self._in_menu = False
        # Without an advanceable skill #enhance only lists skills; ESC (the default) closes it.
        self._menu_keys = [_FIRST] if _PICK_SKILL in self._obs["tty_chars"].tobytes() else []
        self._resolve()

    def _end_captions(self) -> list[str]:
        self._captions.append(self._message)
        return self._captions

    def _policy_obs(self) -> dict[str, np.ndarray]:
        return {key: self._obs[key].copy() for key in POLICY_KEYS}
