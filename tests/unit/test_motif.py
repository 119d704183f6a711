"""Offline Motif: reading annotator sinks, fitting a hidden preference rule that generalises to
unseen captions, Motif's training schedule and dataset statistics, the saved model file, and the
frozen reward thresholded at a dataset quantile."""

import argparse
import inspect
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from oni_core.annotations import LabelRecord
from tests.support.sink_records import PROMPT_SHA256, SINK_FIELDS, pair_line
from trainer import motif_cli
from trainer.rewards import motif
from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.motif import (
    QUANTILE_LEVELS,
    MotifReward,
    dataset_statistics,
    load_motif_model,
    load_pair_records,
    load_pairs,
    pair_sources,
    save_motif_model,
    split_pairs,
    train_motif_model,
)
from trainer.rewards.normalisation import RunningMeanStd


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
    # lr 1e-3, batch 64 and 50 steps (Motif: 1e-5, 1024, 10 epochs) so that the fit takes seconds.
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


def test_defaults_are_motifs_official_reward_training() -> None:
    # Motif README: train_reward.py --batch_size 1024 --reward_lr 1e-5 --num_epochs 10, an 80/20
    # random_split; RL with --eps_threshold_quantile 0.5.
    official = {"epochs": 10, "steps": None, "batch_size": 1024, "lr": 1e-5, "val_fraction": 0.2}
    defaults = inspect.signature(train_motif_model).parameters
    assert {name: defaults[name].default for name in official} == official
    commands = argparse.ArgumentParser().add_subparsers()
    motif_cli.add_motif_parser(commands)
    args = commands.choices["motif"].parse_args(["train", "--pairs", "p.jsonl", "--out", "m.pt"])
    assert {name: getattr(args, name) for name in official} == official
    assert inspect.signature(MotifReward).parameters["nu_quantile"].default == 0.5


def test_training_makes_epochs_of_shuffled_batches(monkeypatch) -> None:
    pairs = [(f"You see here {i} newts.", f"It's wall {i}.", 1) for i in range(50)]
    by_row = {
        row.numpy().tobytes(): caption
        for row, caption in zip(encode_captions([a for a, *_ in pairs]), pairs, strict=True)
    }
    seen: list[list[str]] = []
    logits = motif.bradley_terry_logits

    def record(model, x, pairs):
        seen.append([by_row[row.numpy().tobytes()][0] for row in x[pairs[:, 0]]])
        return logits(model, x, pairs)

    monkeypatch.setattr(motif, "bradley_terry_logits", record)
    _, _, metrics = train_motif_model(pairs, epochs=2, batch_size=16, seed=0)
    # 40 training pairs: batches of 16, 16 and the 8 left, twice, each pass every pair once.
    assert [len(batch) for batch in seen] == [16, 16, 8] * 2
    assert metrics.steps == 6 and metrics.epochs == 2.0 and metrics.batch_size == 16
    train, _ = split_pairs(50, 0.2, seed=0)
    expected = sorted(pairs[i][0] for i in train.tolist())
    first, second = sum(seen[:3], []), sum(seen[3:], [])
    assert sorted(first) == sorted(second) == expected
    assert first != second  # a fresh order each pass


def test_dataset_statistics_weight_pair_occurrences_and_take_unique_quantiles() -> None:
    scores = np.array([0.0, 1.0, 2.0, 10.0])
    # Training pairs only: caption 3 (a validation caption) counts for neither.
    stats, quantiles = dataset_statistics(scores, np.array([[0, 1], [0, 1], [0, 2]]))
    occurrences = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 2.0])
    assert stats.count == 6
    assert stats.mean == pytest.approx(occurrences.mean())
    assert stats.std == pytest.approx(occurrences.std())
    z = (np.array([0.0, 1.0, 2.0]) - occurrences.mean()) / occurrences.std()
    assert [level for level, _ in quantiles] == list(QUANTILE_LEVELS)
    assert len(QUANTILE_LEVELS) == 99 and {0.05, 0.5, 0.95} <= set(QUANTILE_LEVELS)
    values = dict(quantiles)
    assert values[0.5] == pytest.approx(z[1])  # the middle of three unique captions
    assert values[0.25] == pytest.approx((z[0] + z[1]) / 2)  # linear, as torch.quantile
    # Frequency-weighted quantiles would put the median at caption 0 (three of six occurrences).
    assert values[0.5] != pytest.approx(np.quantile((occurrences - stats.mean) / stats.std, 0.5))


def test_statistics_and_quantiles_of_a_fitted_model(trained) -> None:
    pairs, state, stats, metrics = trained
    train, _ = split_pairs(len(pairs), 0.2, seed=0)
    train_pairs = [pairs[i] for i in train.tolist()]
    occurrences = [c for a, b, _ in train_pairs for c in (a, b)]
    unique = list(dict.fromkeys(occurrences))
    with torch.inference_mode():
        model = scorer(state)
        r = model(encode_captions(occurrences)).double().numpy()
        r_unique = model(encode_captions(unique)).double().numpy()
    assert stats.count == len(occurrences) == 2400
    assert stats.mean == pytest.approx(r.mean(), abs=1e-5)
    assert stats.std == pytest.approx(r.std(), rel=1e-4)
    assert metrics.train_captions == len(unique) < len(occurrences)
    z = (r_unique - r.mean()) / r.std()
    expected = np.quantile(z, QUANTILE_LEVELS)
    np.testing.assert_allclose([v for _, v in metrics.quantiles], expected, rtol=1e-4, atol=1e-5)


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
    quantiles = dict(metrics.quantiles)
    reward = MotifReward(path)
    # nu is the dataset's median z (Motif's --eps_threshold_quantile 0.5), not 0 as for ranking.
    assert reward.name == "motif" and reward.nu == quantiles[0.5] != 0.0
    expected = np.where(z > quantiles[0.5], z, 0)
    np.testing.assert_allclose(reward.rewards(probe), expected, rtol=1e-5, atol=1e-6)
    again = MotifReward(path)  # a second load scores identically
    assert np.array_equal(again.rewards(probe), reward.rewards(probe))
    strict = MotifReward(path, nu_quantile=0.9)
    assert strict.nu == quantiles[0.9] > reward.nu
    expected = np.where(z > quantiles[0.9], z, 0)
    np.testing.assert_allclose(strict.rewards(probe), expected, rtol=1e-5, atol=1e-6)
    unthresholded = MotifReward(path, nu_quantile=0)  # Motif's 0.0: no threshold
    np.testing.assert_allclose(unthresholded.rewards(probe), z, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="0.01, 0.02, ..., 0.99"):
        MotifReward(path, nu_quantile=0.537)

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
    torch.save({"format": "oni-motif-1", "model": {}}, path)  # before the dataset quantiles
    with pytest.raises(ValueError, match="older `oni motif train`"):
        load_motif_model(path)
