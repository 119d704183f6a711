"""The episode recorder: a gym wrapper that keeps every frame of some episodes for the viewer.

One env of each rollout worker records (a few traces per worker, as ``--trace-keep`` bounds
them); the rest pass through with nothing but a tag. Recording is a copy of two 24x80 arrays per
step in the rollout worker; the file is written when the episode ends, in that worker, never on
the learner's path. The learner adds each traced step's r_int from the tag that rides in the
observation (``trace_tag``: worker, episode, step), so the viewer shows the reward the agent got.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from trainer.traces.store import EpisodeRecord, last_episode, prune, trace_id, write_episode

NO_TAG = np.full(3, -1.0, dtype=np.float32)


class EpisodeRecorder(gym.Wrapper):
    """Records one episode in ``every`` into ``directory`` as ``<prefix>-<episode>``, keeping the
    newest ``keep``. ``info["trace_tag"]`` names the trace step each step's reward belongs to
    (the reset after an episode's end names that episode's last step); ``NO_TAG`` when untraced.

    Reads ``obs["tty_chars"]``, ``obs["tty_colors"]`` and the info of the wrappers inside
    (``captions``, ``caption_count``, ``episode_stats``, ``success``, ``death_reason``,
    ``nethack_seeds``).
    ``tag_worker`` is the number the tag carries (the worker index); ``None`` for no tag.
    """

    def __init__(
        self, env: gym.Env, directory: Path, prefix: str, *, every: int, keep: int,
        source: str = "train", tag_worker: int | None = None,
    ) -> None:  # fmt: skip
        super().__init__(env)
        self.directory = directory
        self.prefix = prefix
        self.every = every
        self.keep = keep
        self.source = source
        self.tag_worker = tag_worker
        self.episode = last_episode(directory, prefix)
        self.record: EpisodeRecord | None = None
        self._last_tag = NO_TAG

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.episode += 1
        self.record = None
        if self.every > 0 and (self.episode - 1) % self.every == 0:
            self.record = EpisodeRecord(
                id=trace_id(self.prefix, self.episode), source=self.source,
                chars=[obs["tty_chars"].copy()], colors=[obs["tty_colors"].copy()],
                captions=[list(info["captions"])], actions=[], r_env=[], counts=[],
                nethack_seeds=info.get("nethack_seeds"),
            )  # fmt: skip
        info["trace_tag"] = self._last_tag
        self._last_tag = NO_TAG
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        record = self.record
        if record is None:
            info["trace_tag"] = NO_TAG
            return obs, reward, terminated, truncated, info
        record.chars.append(obs["tty_chars"].copy())
        record.colors.append(obs["tty_colors"].copy())
        record.captions.append(list(info["captions"]))
        record.actions.append(int(action))
        record.r_env.append(float(reward))
        record.counts.append(float(info["caption_count"]))
        info["trace_tag"] = self._tag(len(record.actions))
        if terminated or truncated:
            success = bool(info.get("success", False))
            record.end = "success" if success else "death" if terminated else "truncated"
            record.stats = info.get("episode_stats")
            record.death_cause = info.get("death_reason") if record.end == "death" else None
            write_episode(self.directory, record)
            prune(self.directory, self.prefix, self.keep)
            self._last_tag = info["trace_tag"]
            self.record = None
        return obs, reward, terminated, truncated, info

    def _tag(self, step: int) -> np.ndarray:
        if self.tag_worker is None:
            return NO_TAG
        return np.array([self.tag_worker, self.episode, step], dtype=np.float32)
