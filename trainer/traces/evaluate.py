"""`oni eval`: play a trained policy without training and record its episodes as traces.

The policy and the run's config come from the run directory (Sample Factory's checkpoint and
``config.json``); so does the reward model, whose r_int the traces show beside each caption as
the learner would have paid it. The traces land in the run's ``traces/`` folder (ids
``eval-...``), where the run page's viewer lists them with the training episodes; with
``--ttyrec`` NLE also writes a ttyrec per episode, which standard players replay.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from oni_core.clocks import clock_of_run
from oni_core.run_layout import EXPERIMENT, RUN_CONFIG, TRACES_DIR, TTYREC_DIR, checkpoint_glob
from oni_core.tasks import TASKS
from trainer.envs.factory import make_env
from trainer.rewards.composite import RewardConfig, composite_reward
from trainer.sf_env import SampleFactoryNetHack
from trainer.traces.recorder import EpisodeRecorder
from trainer.traces.store import append_rewards, trace_id

EVAL_PREFIX = "eval"


def evaluate(args: argparse.Namespace) -> int:
    problem = _check(args)
    if problem:
        print(f"oni eval: error: {problem}", file=sys.stderr)
        return 2
    player = Player(args.run, args.checkpoint)
    directory = args.run / TRACES_DIR
    task = args.task or player.cfg.oni_task
    print(f"oni eval: {player.checkpoint.name} on {task}, {args.episodes} episode(s)", flush=True)
    env = EpisodeRecorder(
        make_env(task, seed=args.seed, max_episode_steps=args.max_episode_steps
                 or player.cfg.oni_max_episode_steps, clock=player.clock,
                 **_ttyrec(directory, args.ttyrec)),
        directory, EVAL_PREFIX, every=1, keep=sys.maxsize, source="eval",
    )  # fmt: skip
    try:
        for _ in range(args.episodes):
            meta = player.play(env, deterministic=args.deterministic)
            print(
                f"oni eval: {meta['id']}: {meta['steps']} steps, {meta['end']}, return "
                f"{meta['return_env']:.2f}, r_int paid {meta['r_int_sum']:.3f}", flush=True,
            )  # fmt: skip
    finally:
        env.close()
        player.close()
    print(f"oni eval: traces in {directory}")
    return 0


def _ttyrec(directory: Path, on: bool) -> dict[str, Any]:
    if not on:
        return {}
    (directory / TTYREC_DIR).mkdir(parents=True, exist_ok=True)
    return {"savedir": str(directory / TTYREC_DIR), "save_ttyrec_every": 1}


def _check(args: argparse.Namespace) -> str | None:
    if args.episodes < 1:
        return f"--episodes must be at least 1, not {args.episodes}"
    if args.task is not None and args.task not in TASKS:
        return f"--task: unknown task {args.task!r} (one of {', '.join(sorted(TASKS))})"
    if not (args.run / RUN_CONFIG).is_file():
        return f"--run: {args.run} holds no trained run (no {RUN_CONFIG})"
    if args.checkpoint is not None and not args.checkpoint.is_file():
        return f"--checkpoint: no such file: {args.checkpoint}"
    if args.checkpoint is None and not _checkpoints(args.run):
        return f"--run: {args.run} has no checkpoint yet"
    return None


def _checkpoints(run_dir: Path) -> list[Path]:
    return sorted((run_dir / EXPERIMENT).glob(checkpoint_glob(0)))


class Player:
    """The run's policy (and reward model) from a checkpoint, playing one episode at a time."""

    def __init__(self, run_dir: Path, checkpoint: Path | None) -> None:
        import torch
        from sample_factory.model.actor_critic import create_actor_critic
        from sample_factory.utils.attr_dict import AttrDict

        from trainer.learner_hook import CHECKPOINT_KEY
        from trainer.methods import make_method
        from trainer.train import register_components

        register_components()
        self.cfg = AttrDict(json.loads((run_dir / RUN_CONFIG).read_text()))
        self.cfg.train_dir = str(run_dir)  # where the run is now, if it was moved
        self.cfg.device = "cpu"  # evaluation plays on the CPU, its reward model with it
        self.checkpoint = checkpoint or _checkpoints(run_dir)[-1]
        self.clock = clock_of_run(self.cfg)
        state = torch.load(self.checkpoint, map_location="cpu", weights_only=False)
        spaces = SampleFactoryNetHack(make_env(self.cfg.oni_task, clock=self.clock))
        self.model = create_actor_critic(self.cfg, spaces.observation_space, spaces.action_space)
        spaces.close()
        self.model.load_state_dict(state["model"])
        self.model.eval()
        self.method = make_method(self.cfg)
        if CHECKPOINT_KEY in state:
            self.method.load_state_dict(state[CHECKPOINT_KEY])
        self.reward_cfg = RewardConfig(
            ext_coeff=self.cfg.oni_ext_coeff, beta=self.cfg.oni_beta,
            count_exponent=self.cfg.oni_count_exponent,
        )  # fmt: skip

    def play(self, env: EpisodeRecorder, deterministic: bool) -> dict[str, Any]:
        """One episode on ``env`` (recorded by it); its rewards go beside its trace."""
        import torch
        from sample_factory.algo.utils.action_distributions import argmax_actions
        from sample_factory.algo.utils.rl_utils import prepare_and_normalize_obs
        from sample_factory.model.model_utils import get_rnn_size

        sf_env = SampleFactoryNetHack(env)
        obs, _ = sf_env.reset()
        rnn = torch.zeros([1, get_rnn_size(self.cfg)], dtype=torch.float32)
        r_int: list[float] = []
        total: list[float] = []
        done = False
        with torch.no_grad():
            while not done:
                batch = {k: torch.from_numpy(np.asarray(v))[None] for k, v in obs.items()}
                out = self.model(prepare_and_normalize_obs(self.model, batch), rnn)
                action = out["actions"]
                if deterministic:
                    action = argmax_actions(self.model.action_distribution())
                rnn = out["new_rnn_states"]
                obs, r_env, terminated, truncated, info = sf_env.step(int(action.reshape(-1)[0]))
                done = terminated or truncated
                # As the learner pays it: nothing for the step that ends the episode.
                paid = 0.0 if done else self._r_int(info["caption"])
                r_int.append(paid)
                # Sample Factory's scale and clip, applied in the rollout worker, then ONI's.
                sampled = np.clip(float(r_env) * self.cfg.reward_scale, -self.cfg.reward_clip,
                                  self.cfg.reward_clip)  # fmt: skip
                total.append(float(composite_reward(
                    self.reward_cfg, np.array([sampled]), np.array([paid]),
                    np.array([info["caption_count"]]),
                )[0]))  # fmt: skip
        trace = trace_id(EVAL_PREFIX, env.episode)
        append_rewards(env.directory, trace, range(1, len(r_int) + 1), r_int, total)
        meta = json.loads((env.directory / f"{trace}.json").read_text())
        meta["r_int_sum"] = float(sum(r_int))
        return meta

    def _r_int(self, caption: str) -> float:
        return float(self.method.rewards([caption], np.ones(1, dtype=np.int64))[0])

    def close(self) -> None:
        self.method.close()
