"""Offline Motif: reading annotator sinks, fitting a hidden preference rule that generalises to
unseen captions, the dataset statistics, the saved model file, and the frozen reward."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from backend.schemas.annotations import LabelRecord
from tests.sink_records import PROMPT_SHA256, SINK_FIELDS, pair_line
from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.motif import (
    MotifReward,
    load_motif_model,
    load_pair_records,
    load_pairs,
    pair_sources,
    save_motif_model,
    train_motif_model,
)
from trainer.rewards.ranking import RunningMeanStd


def write_sink(path: Path, lines: list[str], cut_tail: str = "") -> Path:
    path.write_text("".join(line + "\n" for line in lines) + cut_tail)
    return path


# -- the dataset ----------------------------------------------------------------------------------


def test_load_pairs_keeps_ok_pairs_and_ties_and_skips_the_rest(tmp_path: Path) -> None:
    label = LabelRecord(caption="It's a wall.", value=0.0, status="ok", **SINK_FIELDS)
    lines = [
        pair_line("You kill the newt!", "It's a wall.", 1),
        label.model_dump_json(),
        pair_line("You hear a door.", "The newt bites!", None, status="parse_failure"),
        pair_line("It's a wall.", "It's a wall.", 0),
        pair_line("It's a wall.", "5 gold pieces.", 2),
    ]
    cut = pair_line("a", "b", 1)[:40]  # a killed annotator's half-written line
    path = write_sink(tmp_path / "labels.jsonl", lines, cut_tail=cut)
    assert load_pairs([path]) == [
        ("You kill the newt!", "It's a wall.", 1),
        ("It's a wall.", "It's a wall.", 0),
        ("It's a wall.", "5 gold pieces.", 2),
    ]
    second = write_sink(tmp_path / "more.jsonl", [pair_line("x", "y", 2)])
    assert load_pairs([path, second])[-1] == ("x", "y", 2)
    records = load_pair_records([path])
    assert pair_sources(records) == {
        "models": ["stub-llm"],
        "prompt_sha256": [PROMPT_SHA256],
        "goals": ["default"],
    }


@pytest.mark.parametrize(
    "bad",
    [
        "{not json",
        json.dumps({"kind": "pair", "caption_a": "a"}),  # fields missing
        json.dumps({"kind": "opinion"}),
        pair_line("a", "b", None),  # ok without a preference
    ],
)
def test_load_pairs_names_the_file_and_line_of_a_malformed_record(tmp_path: Path, bad: str) -> None:
    path = write_sink(
        tmp_path / "labels.jsonl", [pair_line("a", "b", 1), bad, pair_line("c", "d", 2)]
    )
    with pytest.raises(ValueError, match=r"labels\.jsonl:2: "):
        load_pairs([path])


# -- fitting --------------------------------------------------------------------------------------

ITEMS = ["newt", "jackal", "door", "wall", "dagger", "apple", "arrow", "fountain", "altar"]
TEMPLATES = ["You see here {n} {item}.", "$ - {n} {item}.", "You find {n} {item} here."]


def captions(item: str, numbers: range) -> list[str]:
    return [t.format(n=n, item=item) for t in TEMPLATES for n in numbers]


def rule(a: str, b: str) -> int:
    """The hidden preference: gold beats anything else; otherwise (identical captions included) a
    tie."""
    gold_a, gold_b = "gold" in a, "gold" in b
    return 0 if gold_a == gold_b else 1 if gold_a else 2


def synthetic_pairs(n: int, seed: int) -> list[tuple[str, str, int]]:
    rng = np.random.default_rng(seed)
    gold = captions("gold pieces", range(2, 40))
    other = [c for item in ITEMS for c in captions(item, range(2, 12))]
    pool = gold + other
    pairs = []
    for _ in range(n):
        a = str(rng.choice(gold if rng.random() < 0.4 else other))
        b = a if rng.random() < 0.1 else str(rng.choice(pool))
        pairs.append((a, b, rule(a, b)))
    return pairs


@pytest.fixture(scope="module")
def trained() -> tuple[list, dict, RunningMeanStd, object]:
    pairs = synthetic_pairs(1500, seed=0)
    # lr 1e-3 and batch 64 (the paper: 1e-5, 256) so that the fit takes a few seconds of CPU.
    state, stats, metrics = train_motif_model(
        pairs, steps=50, lr=1e-3, batch_size=64, seed=0, val_fraction=0.2
    )
    return pairs, state, stats, metrics


def scorer(state: dict) -> CharCNN:
    model = CharCNN()
    model.load_state_dict(state)
    return model.eval()


def test_training_recovers_the_hidden_rule_on_unseen_captions(trained) -> None:
    pairs, state, stats, metrics = trained
    assert metrics.pairs == 1500 and metrics.val_pairs == 300 and metrics.train_pairs == 1200
    assert metrics.val_accuracy > 0.8
    seen = {c for a, b, _ in pairs for c in (a, b)}
    unseen_gold = captions("gold pieces", range(1000, 1004))
    unseen_other = [
        c for item in ("lichen", "scroll", "boulder") for c in captions(item, range(50, 53))
    ]
    assert not seen & {*unseen_gold, *unseen_other}
    with torch.inference_mode():
        model = scorer(state)
        gold, other = model(encode_captions(unseen_gold)), model(encode_captions(unseen_other))
    accuracy = (gold[:, None] > other[None, :]).float().mean().item()
    assert accuracy > 0.8


def test_statistics_count_every_occurrence_of_a_caption(trained) -> None:
    pairs, state, stats, _ = trained
    occurrences = [c for a, b, _ in pairs for c in (a, b)]
    with torch.inference_mode():
        r = scorer(state)(encode_captions(occurrences)).double().numpy()
    assert stats.count == len(occurrences) == 3000
    assert stats.mean == pytest.approx(r.mean(), abs=1e-5)
    assert stats.std == pytest.approx(r.std(), rel=1e-4)


def test_progress_and_seeding() -> None:
    pairs = synthetic_pairs(100, seed=1)
    calls = []
    first = train_motif_model(
        pairs, steps=5, batch_size=8, seed=3, eval_every=2, progress=lambda *a: calls.append(a)
    )
    assert [step for step, *_ in calls] == [2, 4, 5]
    assert all(math.isfinite(loss) for _, loss, _ in calls)
    second = train_motif_model(pairs, steps=5, batch_size=8, seed=3)
    for name, weights in first[0].items():
        assert torch.equal(weights, second[0][name]), name
    assert first[1] == second[1]
    with pytest.raises(ValueError, match="val_fraction"):
        train_motif_model(pairs, steps=1, val_fraction=1.0)


# -- the model file and the reward ----------------------------------------------------------------


def test_save_load_round_trip_and_the_frozen_reward(trained, tmp_path: Path) -> None:
    pairs, state, stats, metrics = trained
    path = tmp_path / "motif.pt"
    sources = {"models": ["stub-llm"], "prompt_sha256": ["ab" * 32], "goals": ["default"]}
    save_motif_model(path, state, stats, metrics, sources)
    saved = load_motif_model(path)
    assert saved.stats == stats and saved.sources == sources
    assert saved.metrics["pairs"] == 1500 and saved.metrics["val_accuracy"] == metrics.val_accuracy

    probe = ["$ - 25 gold pieces.", "You see here 3 wall.", "It's a wall.", ""]
    with torch.inference_mode():
        r = scorer(state)(encode_captions(probe)).double().numpy()
    z = (r - stats.mean) / stats.std
    reward = MotifReward(path)
    assert reward.name == "motif" and reward.nu == 0.0
    np.testing.assert_allclose(reward.rewards(probe), np.where(z > 0, z, 0), rtol=1e-5, atol=1e-6)
    again = MotifReward(path)  # a second load scores identically
    assert np.array_equal(again.rewards(probe), reward.rewards(probe))
    strict = MotifReward(path, nu_quantile=0.8413447)  # nu = 1
    np.testing.assert_allclose(strict.rewards(probe), np.where(z > 1, z, 0), rtol=1e-5, atol=1e-6)

    # Frozen: scoring never moves the statistics, and no caption is offered to an LLM.
    reward.rewards(probe * 50)
    assert reward.normalisation == stats
    assert not reward.wants_annotation("$ - 25 gold pieces.")
    assert reward.rewards([]).shape == (0,)
    assert 0.0 <= reward.stats()["oni_reward_sparsity"] <= 1.0


def test_state_dict_resumes_only_with_the_same_model(trained, tmp_path: Path) -> None:
    pairs, state, stats, metrics = trained
    path, other = tmp_path / "motif.pt", tmp_path / "other.pt"
    save_motif_model(path, state, stats, metrics, {})
    shifted = RunningMeanStd(stats.count, stats.mean + 1.0, stats.m2)
    save_motif_model(other, state, shifted, metrics, {})

    checkpoint = MotifReward(path).state_dict()
    assert set(checkpoint) == {"model_path", "normalisation"}
    MotifReward(path).load_state_dict(checkpoint)
    with pytest.raises(ValueError, match="different normalisation"):
        MotifReward(other).load_state_dict(checkpoint)


def test_a_file_that_is_not_a_motif_model_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "policy.pt"
    torch.save({"model": {}}, path)
    with pytest.raises(ValueError, match="not a Motif reward model"):
        load_motif_model(path)
