"""bench/learning.py's reading of what a run's reward paid: each step's r_int belongs to the
step's final message, and steps no learner batch has reached yet are not counted."""

from pathlib import Path

import numpy as np

from bench.learning import paid_by_caption
from trainer.traces.store import EpisodeRecord, append_rewards, write_episode

SCREEN = np.zeros((24, 80), dtype=np.uint8)


def test_r_int_is_counted_against_each_steps_final_message(tmp_path: Path) -> None:
    captions = [
        ["Hello Agent, welcome to NetHack!"],  # the reset frame: no step, no reward
        ["You kill the newt!"],
        [""],
        ["You see here a gold piece.", "$ - 12 gold pieces."],  # the reward reads the last page
        [""],
        ["It's a wall."],  # in no learner batch yet
    ]
    steps = len(captions) - 1
    write_episode(tmp_path, EpisodeRecord(
        id="w000-000001", source="train", chars=[SCREEN] * (steps + 1),
        colors=[SCREEN] * (steps + 1), captions=captions, actions=[0] * steps,
        r_env=[0.0] * steps, counts=[1.0] * steps,
    ))  # fmt: skip
    append_rewards(tmp_path, "w000-000001", [1, 2], [0.5, 0.0], [0.5, 0.0])
    append_rewards(tmp_path, "w000-000001", [3, 4], [0.25, 1.0], [0.25, 1.0])

    traces, scored, paid_steps, paid = paid_by_caption(tmp_path)

    assert (traces, scored, paid_steps) == (1, 4, 3)
    assert paid == {"You kill the newt!": 0.5, "$ - 12 gold pieces.": 0.25, "": 1.0}
