"""Captions: the NetHack messages that ONI annotates, and their per-episode counts N(c).

A caption is the text of NLE's 256-byte ``message`` observation, decoded by
:func:`decode_caption`. That one function defines the caption strings used everywhere (hash
table keys, annotator queue, SQL ``captions.text``), so it must stay stable:

* bytes are decoded as latin-1, which maps every byte to one character and never fails;
* the text ends at the first NUL. NLE zero-pads the buffer, so this equals
  ``rstrip("\\x00")`` and additionally ignores any stale bytes after a NUL;
* trailing whitespace is stripped: NetHack leaves a space after prompts
  ("... [yn] (n) ") and the padding must not make two captions differ. Leading and inner
  whitespace is kept (NetHack joins messages on one line with two spaces).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np


def decode_caption(message: np.ndarray | bytes) -> str:
    """The caption of one ``message`` observation (see the module docstring for the rules)."""
    raw = message if isinstance(message, bytes) else message.tobytes()
    return raw.split(b"\0", 1)[0].decode("latin-1").rstrip()


def messages_before_prompt(line: str) -> str:
    """The messages shown on the same top line before a prompt, or "" if there are none.

    NetHack appends a question to what is already on the top line, separated like any two
    messages by two spaces ("Beware, there will be no return!  Still climb? [yn] (n)"). When the
    wrapper answers the prompt itself, the earlier part is still a message the agent caused.
    """
    head, sep, _prompt = line.rpartition("  ")
    return head.rstrip() if sep else ""


class EpisodeCaptionCounter:
    """N(c): how often each caption has been seen in the current episode."""

    def __init__(self) -> None:
        self._counts: dict[str, int] = {}

    def reset(self) -> None:
        self._counts.clear()

    def add(self, caption: str) -> int:
        """Count one sighting of ``caption`` and return its count including this one."""
        count = self._counts.get(caption, 0) + 1
        self._counts[caption] = count
        return count

    def count(self, caption: str) -> int:
        return self._counts.get(caption, 0)

    def items(self) -> Iterator[tuple[str, int]]:
        return iter(self._counts.items())

    def __len__(self) -> int:
        return len(self._counts)


class CaptionCountWrapper(gym.Wrapper):
    """Counts every caption of ``info["captions"]`` per episode and reports N(c).

    Adds to the info of ``reset`` and ``step``:

    * ``caption``: the step's caption, i.e. the caption of ``obs["message"]`` (may be "");
    * ``caption_count``: N(caption) in this episode, this sighting included (>= 1);
    * ``caption_counts``: N(c) after each entry of ``info["captions"]``, in the same order.

    Every caption seen counts, the ``--More--`` pages included, and so does the empty caption of
    a step without a message (harmless: it earns no intrinsic reward, and counting it keeps
    ``caption_count`` defined on every step).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.counter = EpisodeCaptionCounter()

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.counter.reset()
        self._count(info)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._count(info)
        return obs, reward, terminated, truncated, info

    def _count(self, info: dict[str, Any]) -> None:
        captions: list[str] = info["captions"]
        info["caption_counts"] = counts = [self.counter.add(c) for c in captions]
        info["caption"] = captions[-1]
        info["caption_count"] = counts[-1]
