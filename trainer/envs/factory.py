"""``make_env``: the full ONI NetHack env, built from gymnasium wrappers around NLE."""

from __future__ import annotations

import gymnasium as gym

from oni_core.clocks import DEFAULT_CLOCK
from oni_core.tasks import TaskSpec, get_task
from trainer.envs.base import KeyNLE
from trainer.envs.captions import CaptionCountWrapper
from trainer.envs.macros import MacroWrapper
from trainer.envs.stats import EpisodeStatsWrapper
from trainer.envs.tasks import TaskRewardWrapper

# NLE's default episode cap, which the paper's runs kept; counted in agent steps here.
DEFAULT_MAX_EPISODE_STEPS = 5000


def make_env(
    task: str | TaskSpec,
    seed: int | None = None,
    max_episode_steps: int | None = None,
    clock: str = DEFAULT_CLOCK,
    **nle_kwargs: object,
) -> gym.Env:
    """The wrapped env for ``task`` (a name of ``TASKS`` or a ``TaskSpec``).

    ``seed`` seeds the sequence of games of all later resets that get no seed of their own;
    ``None`` draws fresh entropy (see ``KeyNLE``: each game's NetHack seeds are in the reset
    info either way). ``max_episode_steps`` (default 5000) truncates episodes in agent steps.
    ``clock`` is the date NetHack reads (``trainer.envs.clock.CLOCKS``; ``host``: the real one).
    ``nle_kwargs`` go to ``nle.env.base.NLE`` (e.g. ``character``, ``wizard``,
    ``savedir``/``save_ttyrec_every``).

    Layers, inside out: KeyNLE (raw keys) -> MacroWrapper (28 actions, macros, captions) ->
    CaptionCountWrapper (N(c)) -> TaskRewardWrapper -> TimeLimit -> EpisodeStatsWrapper.
    """
    spec = get_task(task) if isinstance(task, str) else task
    env: gym.Env = KeyNLE(seed=seed, clock=clock, **nle_kwargs)
    env = MacroWrapper(env)
    env = CaptionCountWrapper(env)
    env = TaskRewardWrapper(env, spec)
    env = gym.wrappers.TimeLimit(env, max_episode_steps or DEFAULT_MAX_EPISODE_STEPS)
    return EpisodeStatsWrapper(env)
