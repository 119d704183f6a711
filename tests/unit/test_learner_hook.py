"""The learner's reward assembly on a hand-made batch (trainer/learner_hook.py): the reward of
step t is paid for the caption its action produced (observation t + 1), divided by N(c)^z, and a
step that ends its episode gets no intrinsic reward (its next observation is a new episode's);
label subsampling by the run's seed; a recorded episode's step gets the reward its tag names."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from trainer.learner_hook import (
    CaptionCounts,
    LabelSubsampler,
    OniLearner,
    RewardModelCadence,
    TracedRewards,
)
from trainer.rewards.composite import RewardConfig
from trainer.rewards.retrieval import RetrievalReward

KILL, GOLD, WALL = "You kill the newt!", "You see here 3 gold pieces.", "It's a wall."


def _message(caption: str) -> np.ndarray:
    row = np.zeros(256, dtype=np.uint8)
    raw = caption.encode("latin-1")
    row[: len(raw)] = np.frombuffer(raw, dtype=np.uint8)
    return row


def _learner(tmp_path: Path, method: RetrievalReward) -> OniLearner:
    # The hook's state without Sample Factory's learner machinery around it.
    learner = object.__new__(OniLearner)
    learner.reward_cfg = RewardConfig(ext_coeff=0.1, beta=0.5, count_exponent=3.0)
    learner.method = method
    learner.label_source = None
    learner.subsampler = LabelSubsampler(1.0, seed=1)
    learner.caption_counts = CaptionCounts(tmp_path / "captions.jsonl")
    learner.traced_rewards = TracedRewards(tmp_path / "traces")
    learner.oni_stats = {}
    return learner


def test_reward_of_step_t_is_the_next_captions_and_zero_at_episode_ends(tmp_path: Path) -> None:
    method = RetrievalReward()
    method.add_labels({KILL: 1.0, GOLD: 1.0, WALL: 0.0})
    # Two trajectories of 4 steps: 5 observations each (the last one bootstraps).
    captions = [[WALL, KILL, KILL, GOLD, KILL], [GOLD, WALL, KILL, "", GOLD]]
    counts = [[1, 1, 2, 1, 1], [1, 1, 1, 1, 1]]  # N(c) so far in the episode, per observation
    dones = [[False, False, False, True], [False, False, False, False]]
    env = [[1.0, 0.0, 2.0, 0.0], [0.0, 0.0, 0.0, 10.0]]
    # Observation 2 of trajectory 0 is step 7 of a recorded episode (worker 3's episode 4).
    tags = np.full((2, 5, 3), -1.0, dtype=np.float32)
    tags[0, 2] = (3, 4, 7)
    batch = {
        "obs": {
            "message": torch.from_numpy(np.array([[_message(c) for c in t] for t in captions])),
            "caption_count": torch.tensor(counts, dtype=torch.float32).unsqueeze(-1),
            "trace_tag": torch.from_numpy(tags),
        },
        "dones": torch.tensor(dones),
        "rewards": torch.tensor(env),
    }
    learner = _learner(tmp_path, method)
    learner._add_intrinsic_reward(batch)
    learner.traced_rewards.close()
    expected = [
        # KILL (N 1) pays 0.5; KILL again (N 2) pays 0.5 / 8; GOLD pays 0.5; the terminal step's
        # next observation (KILL) is a new episode's: no intrinsic reward, only 0.1 * r_env.
        [0.1 * 1.0 + 0.5, 0.5 / 8, 0.1 * 2.0 + 0.5, 0.0],
        # WALL 0; KILL 0.5; "" unlabelled 0; GOLD 0.5 with the env's 10 * 0.1.
        [0.0, 0.5, 0.0, 0.1 * 10.0 + 0.5],
    ]
    np.testing.assert_allclose(batch["rewards"].numpy(), expected, rtol=1e-6)
    # The recorded step got the reward of the action that led to observation 2: KILL's r_int 1
    # (before N(c)), and what the learner trained on, 0.5 / 8.
    (line,) = (tmp_path / "traces" / "w003-000004.rewards.jsonl").read_text().splitlines()
    assert json.loads(line) == {"steps": [7], "r_int": [1.0], "total": [0.0625]}


def test_label_subsampling_depends_on_the_seed_and_keeps_the_rate() -> None:
    labels = {f"You see here {i} gold pieces.": 1.0 for i in range(5000)}
    first, again, other = (LabelSubsampler(0.1, seed=s).keep(labels) for s in (1, 1, 2))
    assert first == again  # the same seed keeps the same captions
    assert len(first) == pytest.approx(500, rel=0.15) and len(other) == pytest.approx(500, rel=0.15)
    assert len(first.keys() & other.keys()) < 0.2 * len(first)  # about 10% of 10% in common
    assert LabelSubsampler(1.0, seed=3).keep(labels) == labels


def test_reward_model_cadence_is_steps_per_appo_update_between_reports() -> None:
    cadence = RewardModelCadence()
    cadence.appo_updates = 3
    assert cadence.report(500.0) is None  # a resumed model's 500 past steps are not this run's
    cadence.appo_updates = 4
    assert cadence.report(506.0) == 1.5
    assert cadence.report(506.0) is None  # no APPO update since the last report
    cadence.appo_updates = 2
    assert cadence.report(506.0) == 0.0
