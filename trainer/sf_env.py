"""The NetHack env as Sample Factory sees it: the policy's observation keys plus N(c) and the
trace tag.

``caption_count`` and ``trace_tag`` ride in the observation (not the info dict) because only
observations reach the learner's batch, where the episodic normalisation r_int / N(c)^z is applied
and traced steps get their rewards written (trainer/traces/). The policy reads neither.
"""

from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from oni_core.run_layout import TRACES_DIR
from trainer.envs.factory import make_env
from trainer.lifetime import die_with_parent_if_worker
from trainer.traces.recorder import NO_TAG, EpisodeRecorder
from trainer.traces.store import worker_prefix

POLICY_KEYS = ("tty_chars", "tty_colors", "tty_cursor", "blstats", "message")


class SampleFactoryNetHack(gym.Wrapper):
    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        assert isinstance(env.observation_space, gym.spaces.Dict)  # make_env's: NLE's Dict
        spaces = {key: env.observation_space[key] for key in POLICY_KEYS}
        spaces["caption_count"] = gym.spaces.Box(0, np.inf, (1,), np.float32)
        spaces["trace_tag"] = gym.spaces.Box(-1, np.inf, (3,), np.float32)
        self.observation_space = gym.spaces.Dict(spaces)

    def _obs(self, obs: dict[str, Any], info: dict[str, Any]) -> dict[str, Any]:
        out = {key: obs[key] for key in POLICY_KEYS}
        out["caption_count"] = np.array([info["caption_count"]], dtype=np.float32)
        out["trace_tag"] = info.get("trace_tag", NO_TAG)
        return out

    def reset(self, **kwargs: Any) -> tuple[dict[str, Any], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return self._obs(obs, info), info

    def step(self, action: int) -> tuple[dict[str, Any], SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if "episode_stats" in info:
            # Sample Factory forwards this dict to the runner's episodic statistics.
            info["episode_extra_stats"] = info["episode_stats"]
        return self._obs(obs, info), reward, terminated, truncated, info


def make_sf_env(full_env_name: str, cfg: Any, env_config: Any, render_mode: str | None = None):
    die_with_parent_if_worker()  # the first ONI code in a rollout worker
    seed = None
    if cfg.seed is not None and env_config is not None:
        # Distinct, reproducible seeds per env instance.
        seed = cfg.seed * 10_000 + env_config.worker_index * 100 + env_config.env_id
    env = make_env(
        cfg.oni_task, seed=seed, max_episode_steps=cfg.oni_max_episode_steps,
        clock=cfg.oni_nethack_clock,
    )  # fmt: skip
    # The first env of each rollout worker records episodes for the run page's viewer.
    if env_config is not None and env_config.vector_index == 0 and cfg.oni_trace_every > 0:
        worker = env_config.worker_index
        env = EpisodeRecorder(
            env, Path(cfg.train_dir) / TRACES_DIR, worker_prefix(worker),
            every=cfg.oni_trace_every, keep=cfg.oni_trace_keep, tag_worker=worker,
        )  # fmt: skip
    return SampleFactoryNetHack(env)
