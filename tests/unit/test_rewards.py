"""The composite reward r = ext_coeff * r_env + beta * r_int(c) / N(c)^z against hand values."""

import numpy as np
import pytest

from bench.corpus import corpus_captions
from trainer.envs import count_kills
from trainer.labels import ScriptedLabelSource
from trainer.rewards.composite import RewardConfig, composite_reward, decode_captions
from trainer.rewards.retrieval import RetrievalReward


def _messages(*captions: str) -> np.ndarray:
    out = np.zeros((len(captions), 256), dtype=np.uint8)
    for row, caption in zip(out, captions, strict=True):
        raw = caption.encode("latin-1")
        row[: len(raw)] = np.frombuffer(raw, dtype=np.uint8)
    return out


def test_score_scaling_and_episodic_normalisation() -> None:
    cfg = RewardConfig(ext_coeff=0.1, beta=0.5, count_exponent=3.0)
    env = np.array([20.0, 0.0, 0.0, 5.0])
    r_int = np.array([1.0, 1.0, 1.0, 0.0])
    counts = np.array([1.0, 2.0, 3.0, 1.0])
    # 0.1*20 + 0.5*1/1 = 2.5;  0.5/8 = 0.0625;  0.5/27;  0.1*5 = 0.5
    expected = [2.5, 0.0625, 0.5 / 27, 0.5]
    np.testing.assert_allclose(composite_reward(cfg, env, r_int, counts), expected, rtol=1e-6)


def test_sparse_task_scaling_and_reward_free_setting() -> None:
    r_int, counts = np.array([1.0]), np.array([1.0])
    sparse = composite_reward(
        RewardConfig(ext_coeff=10.0, beta=0.5), np.array([50.0]), r_int, counts
    )
    free = composite_reward(RewardConfig(ext_coeff=0.0, beta=0.5), np.array([50.0]), r_int, counts)
    assert sparse[0] == pytest.approx(500.5)
    assert free[0] == pytest.approx(0.5)


def test_zero_count_is_treated_as_first_sighting() -> None:
    cfg = RewardConfig(ext_coeff=0.0, beta=1.0)
    assert composite_reward(cfg, np.zeros(1), np.ones(1), np.zeros(1))[0] == pytest.approx(1.0)


def test_decode_captions_dedupes_rows_and_maps_back() -> None:
    messages = _messages("You kill the newt!", "", "You kill the newt!", "5 gold pieces.")
    captions, inverse = decode_captions(messages.reshape(2, 2, 256))
    assert sorted(captions) == ["", "5 gold pieces.", "You kill the newt!"]
    assert inverse.shape == (2, 2)
    assert [captions[i] for i in inverse.ravel()] == [
        "You kill the newt!",
        "",
        "You kill the newt!",
        "5 gold pieces.",
    ]


def test_decode_is_latin1() -> None:
    (caption,), _ = decode_captions(_messages("Élbereth"))
    assert caption == "Élbereth"


class CountingRetrieval(RetrievalReward):
    def __init__(self) -> None:
        super().__init__()
        self.looked_up: list[str] = []

    def rewards(self, captions: list[str]) -> np.ndarray:
        self.looked_up += captions
        return super().rewards(captions)


def test_one_lookup_per_unique_caption() -> None:
    method = CountingRetrieval()
    method.add_labels({"You kill the newt!": 1.0, "It's a wall.": 0.0})
    messages = _messages(*(["It's a wall."] * 50 + ["You kill the newt!"] * 3 + ["?"]))
    captions, inverse = decode_captions(messages)
    r_int = method.rewards(captions)[inverse]
    assert sorted(method.looked_up) == sorted(["It's a wall.", "You kill the newt!", "?"])
    assert r_int.tolist() == [0.0] * 50 + [1.0] * 3 + [0.0]


def test_retrieval_table_unlabelled_is_zero_and_later_label_wins() -> None:
    method = RetrievalReward()
    assert method.rewards(["5 gold pieces."]).tolist() == [0.0]
    assert method.wants_annotation("5 gold pieces.")
    method.add_labels({"5 gold pieces.": 1.0})
    assert not method.wants_annotation("5 gold pieces.")
    method.add_labels({"5 gold pieces.": 0.0})  # a human correction replaces the LLM's label
    assert method.rewards(["5 gold pieces."]).tolist() == [0.0]

    restored = RetrievalReward()
    restored.load_state_dict(method.state_dict())
    assert restored.table == {"5 gold pieces.": 0.0}


def test_scripted_label_source_labels_by_rule_once_polled() -> None:
    source = ScriptedLabelSource()
    source.offer({"You kill the newt!": 3, "It's a wall.": 1})
    assert source.poll() == {"You kill the newt!": 1.0, "It's a wall.": 0.0}
    assert source.poll() == {}


def test_scripted_rule_pays_the_heros_measured_behaviours_only() -> None:
    """The bench reads kills and the purse; the rule must pay those and not look-alikes."""
    label = ScriptedLabelSource().label
    helpful = [
        "You kill the newt!",
        "You destroy the kobold zombie!",
        "You swap places with your kitten.  $ - 4 gold pieces.",
        "$ - 1 gold piece.",
        "You kill the lichen!  Welcome to experience level 2.",
    ]
    unhelpful = [
        "The kitten picks up a gold piece.",  # the pet's gold never reaches the purse
        "The little dog drops a gold piece.  It's a wall.",
        "Hello Agent, welcome to NetHack!  You are a neutral male human Caveman.",
        "l - a golden potion.",
        "The kitten kills the newt.",  # not the hero's kill, not counted by ``kills``
        "It's a wall.",
    ]
    assert [label(c) for c in helpful] == [1.0] * len(helpful)
    assert [label(c) for c in unhelpful] == [0.0] * len(unhelpful)
    # Every caption the ``kills`` statistic counts is one the rule pays.
    assert all(label(c) == 1.0 for c in corpus_captions() if count_kills([c]))
