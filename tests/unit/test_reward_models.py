"""ONI-classification and ONI-ranking: the char-CNN, the reward equations against hand values,
Bradley-Terry fitting, generalisation to unseen captions, the 25k rule, the feedback thread's
scheduling, the lock-free weight swap and checkpoint round trips."""

import copy
import math
import os
import re
import threading
import time

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from bench.corpus import corpus_captions
from trainer.methods import REWARD_OPTIONS
from trainer.rewards import reward_model
from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.classification import ClassificationReward, classification_reward
from trainer.rewards.normalisation import RunningMeanStd, ranking_reward
from trainer.rewards.pace import Pace
from trainer.rewards.ranking import RankingReward, bradley_terry_logits
from trainer.rewards.retrieval import RetrievalReward
from trainer.rewards.reward_model import (
    OnlineRewardModel,
    ScoreCache,
    is_held_out,
    score_captions,
)


def _wait_for(condition, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


# -- the encoder ----------------------------------------------------------------------------------


def test_encode_captions_pads_truncates_and_uses_latin1() -> None:
    x = encode_captions(["ab", "Élbereth", "x" * 300])
    assert x.shape == (3, 256) and x.dtype == torch.uint8
    assert x[0, :3].tolist() == [97, 98, 0] and int(x[0].sum()) == 97 + 98
    assert x[1, 0].item() == 0xC9  # É is one latin-1 byte
    assert x[2].tolist() == [ord("x")] * 256
    assert encode_captions([]).shape == (0, 256)


def test_char_cnn_shapes_follow_the_pooling_arithmetic() -> None:
    model = CharCNN()
    x = encode_captions(["You kill the newt!", "", "5 gold pieces.", "It's a wall."])
    lengths = []
    h = model.embedding(x.long()).transpose(1, 2)
    for layer in model.conv:
        h = layer(h)
        if isinstance(layer, torch.nn.MaxPool1d):
            lengths.append(h.shape[-1])
    # 256 -k7-> 250 -pool-> 83 -k7-> 77 -pool-> 25 -k3-> 23 -k3-> 21 -k3-> 19 -pool-> 6
    assert lengths == [83, 25, 6]
    assert sum(isinstance(m, torch.nn.Conv1d) for m in model.conv) == 5
    assert model.features(x).shape == (4, 64, 6)
    assert [m.out_features for m in model.head if isinstance(m, torch.nn.Linear)] == [
        128,
        256,
        512,
        1,
    ]
    assert model(x).shape == (4,)


@pytest.mark.parametrize(
    "captions",
    [
        ["", ""],
        ["a", ""],
        ["You kill the newt!", "", "5 gold pieces."],
        ["x" * 26, "y" * 27, "z" * 28],  # around the last layer's stride in bytes (27)
        ["w" * 135, "v" * 239, "u" * 240],  # the last output's receptive field ends at 239
        ["Hello Agent, welcome to NetHack!  You are a neutral male gnomish Wizard.", "x" * 300],
    ],
)
def test_char_cnn_runs_only_over_caption_bytes_and_equals_the_full_width_stack(
    captions: list[str],
) -> None:
    """CharCNN.features skips the windows that hold only padding; scores and gradients must be
    those of the plain stack over all 256 bytes, whatever the captions' lengths."""
    torch.manual_seed(3)
    model = CharCNN()
    torch.nn.init.normal_(model.embedding.weight[1:])  # keep the padding row at its zeros
    x = encode_captions(captions)

    def full_width(m: CharCNN) -> torch.Tensor:
        return m.head_scores(m.full_width_features(x))

    reference = copy.deepcopy(model)
    torch.testing.assert_close(model(x), full_width(reference), rtol=1e-5, atol=1e-6)
    model(x).sum().backward()
    full_width(reference).sum().backward()
    for (name, p), q in zip(model.named_parameters(), reference.parameters(), strict=True):
        torch.testing.assert_close(p.grad, q.grad, rtol=1e-4, atol=1e-6, msg=name)


# -- reward equations on hand values --------------------------------------------------------------


def test_classification_reward_threshold_and_probability() -> None:
    logits = torch.tensor([-2.0, 0.0, 0.1, 3.0])
    # sigmoid: 0.1192, 0.5, 0.5250, 0.9526; 0.5 itself is not > eta
    assert classification_reward(logits, eta=0.5, threshold=True).tolist() == [0, 0, 1, 1]
    assert classification_reward(logits, eta=0.6, threshold=True).tolist() == [0, 0, 0, 1]
    np.testing.assert_allclose(
        classification_reward(logits, eta=0.5, threshold=False),
        [0.119203, 0.5, 0.524979, 0.952574],
        rtol=1e-5,
    )


def test_bradley_terry_loss_with_a_tie() -> None:
    # Hand scores r(a) = 1, r(b) = 0 enter through a stub model: r(a) - r(b) = 1 for every pair.
    def stub(x: torch.Tensor) -> torch.Tensor:
        return (x[:, 0] == 1).float()

    captions = torch.tensor([[1], [2]])
    pairs = torch.tensor([[0, 1], [0, 1], [0, 1]])
    d = RankingReward()._logits(stub, (captions, pairs))
    targets = torch.tensor([1.0, 0.0, 0.5])  # a preferred, b preferred, tie
    losses = torch.nn.functional.binary_cross_entropy_with_logits(d, targets, reduction="none")
    log_p = math.log(1 / (1 + math.exp(-1)))  # log P(a > b) = log sigmoid(1)
    log_q = math.log(1 / (1 + math.exp(1)))  # log P(b > a)
    np.testing.assert_allclose(losses.tolist(), [-log_p, -log_q, -(log_p + log_q) / 2], rtol=1e-6)


def test_running_mean_std_and_ranking_reward() -> None:
    running = RunningMeanStd()
    running.update(np.array([1.0, 2.0, 3.0]))
    running.update(np.array([4.0, 5.0]))
    assert running.count == 5 and running.mean == pytest.approx(3.0)
    assert running.std == pytest.approx(math.sqrt(2.0))  # population std of 1..5
    z = (np.array([1.0, 3.0, 4.0, 5.0]) - 3.0) / math.sqrt(2.0)
    np.testing.assert_allclose(
        ranking_reward(np.array([1.0, 3.0, 4.0, 5.0]), running, nu=0.0), [0, 0, z[2], z[3]]
    )
    np.testing.assert_allclose(
        ranking_reward(np.array([1.0, 4.0, 5.0]), running, nu=1.0), [0, 0, z[3]]
    )


def test_running_statistics_weigh_each_caption_by_its_occurrences() -> None:
    """Paper §3.2: mu and sigma are computed over the experience, so a caption seen 40 times in
    a batch counts 40 times (the blank message dominates them as it dominates play)."""
    scores, counts = np.array([0.5, -1.0, 2.0]), np.array([40, 3, 1])
    weighted = RunningMeanStd()
    weighted.update(scores, counts)
    weighted.update(np.array([1.0]), np.array([6]))
    experience = np.repeat([0.5, -1.0, 2.0, 1.0], [40, 3, 1, 6])
    assert weighted.count == 50
    assert weighted.mean == pytest.approx(experience.mean())
    assert weighted.std == pytest.approx(experience.std(), rel=1e-6)

    captions = ["", "You kill the newt!", "It's a wall."]
    for norm in ("running", "experience"):
        method = RankingReward(background=False, norm=norm)
        method.add_pairs([("", "You kill the newt!", 2), ("It's a wall.", "", 0)] * 10)
        method.update(1)
        method.rewards(captions, counts)
        method.rewards(captions[:1], np.array([6]))
        method.update(1)  # publishes: "experience" takes the new model's statistics
        method.rewards(captions[:1])
        with torch.inference_mode():
            r = method.inference_model(encode_captions(captions)).double().numpy()
        paid_by = method.stats()
        if norm == "running":  # every score paid, under the model of its time
            assert method.running.count == 51
        else:  # the paying model's scores of all 50 occurrences before it was published
            assert paid_by["oni_rm_norm_mean"] == pytest.approx(np.repeat(r, [46, 3, 1]).mean())
            variance = np.repeat(r, [46, 3, 1]).var() + 1e-8  # RunningMeanStd.std's epsilon
            assert paid_by["oni_rm_norm_std"] == pytest.approx(np.sqrt(variance), rel=1e-4)
        method.close()


def _learned_ranking(norm: str) -> RankingReward:
    """A ranking model whose held-out pairs show it prefers kills to distant noises."""
    kills = [f"You kill the {m}!" for m in ("newt", "jackal", "rat", "lichen", "gnome", "kobold")]
    walls = [f"You hear {s} in the distance." for s in ("noises", "a door", "bubbling", "digging")]
    base = [(k, w, 1) for k in kills for w in walls] + [(w, k, 2) for k in kills for w in walls]
    method = RankingReward(lr=1e-3, background=False, val_every=1, batch_size=32, norm=norm)
    method.add_pairs([(f"{a} {i}", f"{b} {i}", p) for i in range(48) for a, b, p in base])
    method.update(60)
    assert method.stats()["oni_rm_learned"] == 1.0
    return method


def _shift_every_score(method: RankingReward, by: float) -> None:
    """What Bradley-Terry cannot see: every score moved by one constant (the last layer's bias),
    as a learning model's scores drift; then publish."""
    with torch.no_grad():
        method.train_model.head[-1].bias += by
    method.updates += 1  # as a gradient step that moved only the offset
    method._publish()


def test_experience_statistics_follow_a_drift_of_every_score_and_running_ones_do_not() -> None:
    """--ranking-norm experience: mu and sigma are the paying model's own, so a shift of every
    score, which leaves every preference as it was, leaves every reward as it was. The running
    statistics mix the old scores in: after the shift they pay every caption."""
    stream = ["", "You kill the newt! 7", "You hear noises in the distance. 7", "It's a wall."]
    counts = np.array([40, 1, 5, 4])
    paid = {}
    for norm in ("experience", "running"):
        method = _learned_ranking(norm)
        method.rewards(stream, counts)
        method.update(1)  # publishes: "experience" takes its statistics over what was scored
        for _ in range(20):
            before = method.rewards(stream, counts)
        _shift_every_score(method, by=10 * method.stats()["oni_rm_norm_std"])
        for _ in range(3):  # the learner scores on under the shifted model
            after = method.rewards(stream, counts)
        paid[norm] = (before, after)
        method.close()
    before, after = paid["experience"]
    assert 0 < (before > 0).sum() < len(stream)
    np.testing.assert_allclose(after, before, rtol=1e-3, atol=1e-4)
    before, after = paid["running"]
    assert 0 < (before > 0).sum() < len(stream) and (after > 0).all()


def _batch_with_repeats(method_name: str) -> tuple[OnlineRewardModel, tuple[torch.Tensor, ...]]:
    """A training batch of 256 drawn from a stream where a few captions are most of it."""
    captions = ["", "It's a wall.", *(f"You kill the newt {i}!" for i in range(400))]
    counts = np.array([5000, 3000, *([1] * 400)])
    if method_name == "classification":
        method: OnlineRewardModel = ClassificationReward(background=False, sampling="mixed")
        method.rewards(captions, counts)
        method.add_labels({c: float("kill" in c) for c in captions})
    else:
        method = RankingReward(background=False)  # the blank or the wall in every pair
        method.add_pairs([(captions[i % 2], captions[2 + i % 40], 2) for i in range(600)])
    batch = method._sample(held_out=False, n=256)
    assert batch is not None
    return method, batch


@pytest.mark.parametrize("method_name", ["classification", "ranking"])
def test_a_batch_scores_each_distinct_caption_once_with_every_rows_gradient(
    method_name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Distinct captions (distinct_rows), in chunks of TRAIN_CHUNK on the CPU (_gradient): the
    loss and gradient of scoring every row drawn at once."""
    monkeypatch.setattr(reward_model, "TRAIN_CHUNK", 8)
    method, (captions, rows, targets) = _batch_with_repeats(method_name)
    assert len(targets) == 256 and len(captions) < 0.6 * 256  # the frequent ones drawn again
    assert len({bytes(c.tolist()) for c in captions}) == len(captions)
    assert len(captions) > 2 * reward_model.TRAIN_CHUNK  # several chunks
    model = method.train_model

    every_row = captions[rows]  # what was drawn, repeats and all, each row scored
    if rows.dim() == 2:
        scored = model(every_row[:, 0]) - model(every_row[:, 1])
    else:
        scored = model(every_row)
    model.zero_grad()
    loss = F.binary_cross_entropy_with_logits(scored, targets)
    loss.backward()
    expected = [p.grad.clone() for p in model.parameters()]

    assert method._gradient(model, captions, rows, targets) == pytest.approx(loss.item(), rel=1e-5)
    for got, want in zip((p.grad for p in model.parameters()), expected, strict=True):
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-7)
    method.close()


def test_experience_statistics_come_with_the_model_and_survive_a_resume() -> None:
    method = _learned_ranking("experience")
    method.rewards(["", "You kill the newt! 7"], np.array([30, 2]))
    method.update(1)
    resumed = RankingReward(background=False, seed=1)
    resumed.load_state_dict(method.state_dict())
    captions = ["", "You kill the newt! 7", "You hear a door in the distance. 3"]
    resumed.rewards(captions)
    method.rewards(captions)
    statistics = {key: method.stats()[key] for key in ("oni_rm_norm_mean", "oni_rm_norm_std")}
    assert statistics["oni_rm_norm_std"] > 10 * RunningMeanStd().std  # taken of 32 occurrences
    # The resumed run scores the experience in batches of other shapes: float sums differ in
    # their last bits.
    assert {key: resumed.stats()[key] for key in statistics} == pytest.approx(statistics, rel=1e-5)
    method.close()
    resumed.close()

    fresh = RankingReward(background=False)  # published before the learner scored anything
    fresh.add_pairs([("a", "b", 1)] * 20)
    fresh.update(1)
    fresh._metrics["oni_rm_learned"] = 1.0
    assert fresh.rewards(["a", "b"]).tolist() == [0.0, 0.0]
    fresh.close()


def test_ranking_pays_nothing_until_it_beats_chance_on_held_out_pairs() -> None:
    """An untrained ranking model's scores differ by noise; z = (r - mu) / sigma would blow that
    noise up to full-size rewards. It pays only once held-out pairs show it ranks."""
    kills = [f"You kill the {m}!" for m in ("newt", "jackal", "rat", "lichen", "gnome", "kobold")]
    walls = [f"You hear {s} in the distance." for s in ("noises", "a door", "bubbling", "digging")]
    base = [(k, w, 1) for k in kills for w in walls] + [(w, k, 2) for k in kills for w in walls]
    coin = np.random.default_rng(0)
    noise = [(f"{a} {i}", f"{b} {i}", int(coin.integers(1, 3))) for i in range(16)
             for a, b, _ in base]  # fmt: skip  # preferences at random
    # Other pairs than the noise's: a pair's first answer is the one validated.
    pairs = [(f"{a} {i}", f"{b} {i}", p) for i in range(16, 64) for a, b, p in base]
    method = RankingReward(lr=1e-3, background=False, val_every=1, batch_size=32)
    method.add_pairs(noise)
    method.update(20)
    captions = ["You kill the newt! 99", "You hear noises in the distance. 99"]  # never seen
    stats = method.stats()
    assert stats["oni_rm_val_decided"] >= 20 and stats["oni_rm_learned"] == 0.0
    assert method.running.std < 1.0  # scores close together: z would be large
    assert method.rewards(captions).tolist() == [0.0, 0.0]  # published, nothing learned
    method.add_pairs(pairs)
    method.update(60)
    stats = method.stats()
    assert stats["oni_rm_learned"] == 1.0 and stats["oni_rm_val_accuracy"] > 0.7
    assert method.rewards(captions).tolist()[0] > 0.0  # the preferred caption pays
    method.close()


def test_ranking_validates_on_each_distinct_decided_held_out_pair_once() -> None:
    """Most naturally drawn pairs are ties, and a pair is drawn again and again: a verdict from a
    sample of the whole held-out split would rest on a handful of decided pairs counted several
    times. Validation ranks the distinct decided ones, and a checkpoint keeps them."""
    decided: list[tuple[str, str, int]] = []
    ties: list[tuple[str, str, int]] = []
    trained: list[tuple[str, str, int]] = []
    i = 0
    while len(decided) < 30 or len(ties) < 300:
        a, b = f"You kill the newt {i}!", f"It's a wall {i}."
        if not is_held_out(a, b):
            trained.append((a, b, 1))
        elif len(decided) < 30:
            decided.append((a, b, 1) if i % 2 else (b, a, 2))
        else:
            ties.append((a, b, 0))
        i += 1
    swapped = [(b, a, 3 - p) for a, b, p in decided]
    method = RankingReward(lr=1e-4, background=False, val_every=1, batch_size=32)
    method.add_pairs(decided * 4 + swapped * 4 + ties + trained)
    method.update(1)
    stats = method.stats()
    assert stats["oni_rm_val_decided"] == 30
    x = encode_captions([c for pair in decided for c in pair[:2]])
    with torch.inference_mode():
        logits = bradley_terry_logits(method.train_model, x, torch.arange(len(x)).reshape(-1, 2))
    targets = torch.tensor([1.0 if p == 1 else 0.0 for *_, p in decided])
    loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, targets).item()
    assert stats["oni_rm_val_loss"] == pytest.approx(loss, rel=1e-5)  # ties left out
    resumed = RankingReward(lr=1e-4, background=False, val_every=1, batch_size=32)
    resumed.load_state_dict(method.state_dict())
    resumed.update(1)
    assert resumed.stats()["oni_rm_val_decided"] == 30
    method.close()
    resumed.close()


def test_validation_metrics_expose_a_model_that_answers_negative_everywhere() -> None:
    """95% negatives: "unhelpful" everywhere has 0.95 accuracy, but recall 0, balanced 0.5, and
    it has not learned: the majority's answer is the chance it must beat."""
    targets = torch.tensor([1.0] * 50 + [0.0] * 950)
    everywhere_negative = reward_model.validation_metrics(torch.full((1000,), -3.0), targets)
    assert everywhere_negative["oni_rm_val_accuracy"] == pytest.approx(0.95)
    assert everywhere_negative["oni_rm_val_recall"] == 0.0
    assert everywhere_negative["oni_rm_val_balanced_accuracy"] == pytest.approx(0.5)
    assert everywhere_negative["oni_rm_learned"] == 0.0
    assert "oni_rm_val_precision" not in everywhere_negative  # it never predicts a positive
    # 40 of the 50 positives found, 20 false alarms: 970 right against the majority's 950.
    logits = torch.tensor([3.0] * 40 + [-3.0] * 10 + [3.0] * 20 + [-3.0] * 930)
    good = reward_model.validation_metrics(logits, targets)
    assert good["oni_rm_val_recall"] == pytest.approx(0.8)
    assert good["oni_rm_val_precision"] == pytest.approx(40 / 60)
    assert good["oni_rm_val_balanced_accuracy"] == pytest.approx((0.8 + 930 / 950) / 2)
    assert good["oni_rm_learned"] == 1.0
    # Exact, the test needs no minimum sample: 4 of 4 right is p = 1/16 at a coin flip's chance.
    few = reward_model.validation_metrics(
        torch.tensor([3.0, -3, 3, -3]), torch.tensor([1.0, 0, 1, 0])
    )
    assert few["oni_rm_val_accuracy"] == 1.0 and few["oni_rm_learned"] == 0.0
    eight = torch.tensor([1.0, 0] * 4)  # 8 of 8: p = 1/256
    assert reward_model.validation_metrics(eight * 6 - 3, eight)["oni_rm_learned"] == 1.0
    # Against a majority of 5 in 8, 8 of 8 is p = 0.023; ranking's chance is a coin flip.
    five = torch.tensor([1.0] * 5 + [0.0] * 3)
    assert reward_model.validation_metrics(five * 6 - 3, five)["oni_rm_learned"] == 0.0
    assert reward_model.validation_metrics(five * 6 - 3, five, chance=0.5)["oni_rm_learned"] == 1.0
    assert RankingReward.chance == 0.5


def test_binomial_tail_is_exact() -> None:
    assert reward_model.binomial_tail(7, 7, 0.5) == pytest.approx(1 / 128)
    assert reward_model.binomial_tail(13, 15, 0.5) == pytest.approx((105 + 15 + 1) / 2**15)
    assert reward_model.binomial_tail(0, 10, 0.3) == 1.0
    assert reward_model.binomial_tail(5, 5, 1.0) == 1.0  # chance 1: nothing beats it
    assert reward_model.binomial_tail(950, 1000, 0.95) == pytest.approx(0.54, abs=0.03)


def test_ranking_nu_is_a_standard_normal_quantile() -> None:
    assert RankingReward().nu == 0.0
    assert RankingReward(nu_quantile=0.8413447).nu == pytest.approx(1.0, abs=1e-6)


# -- fitting --------------------------------------------------------------------------------------


def test_bradley_terry_recovers_a_hidden_order() -> None:
    hidden = {
        "You kill the newt!": 5,
        "$ - 12 gold pieces.": 4,
        "$ - 7 gold pieces.": 3,
        "You hear some noises in the distance.": 2,
        "It's a wall.": 1,
        "You hear the footsteps of a guard on patrol.": 0,
    }
    captions = list(hidden)
    pairs = [
        (a, b, 1 if hidden[a] > hidden[b] else 2)
        for i, a in enumerate(captions)
        for b in captions[i + 1 :]
    ]
    assert not any(is_held_out(a, b) for a, b, _ in pairs)  # every comparison is trained on
    model = RankingReward(lr=1e-3, background=False)
    model.add_pairs(pairs)
    model.update(100)
    model.close()
    with torch.inference_mode():
        scores = model.inference_model(encode_captions(captions)).numpy()
    assert list(np.argsort(-scores)) == list(range(6))  # Kendall tau = 1


def _tsv_captions() -> list[str]:
    return corpus_captions()


def test_classifier_generalises_to_unseen_captions_where_retrieval_cannot() -> None:
    rule = re.compile(r"gold|kill")
    captions = _tsv_captions()
    positives = [c for c in captions if rule.search(c)]
    negatives = [c for c in captions if not rule.search(c)]
    rng = np.random.default_rng(0)
    subset = positives + list(rng.choice(negatives, 2 * len(positives), replace=False))
    labels = {c: float(bool(rule.search(c))) for c in subset}

    unseen_positive = [f"You kill the {name}!" for name in ("foobar", "blorp", "zork", "wumpus")]
    unseen_positive += [f"You see here {n} gold pieces." for n in (4711, 987, 31337, 55)]
    unseen_positive += ["$ - 4711 gold pieces.", "The foobar is killed!"]
    unseen_negative = [
        "You see here a foobar corpse.",
        "The foobar bites!",
        "You hit the blorp.",
        "The wumpus misses!",
        "You see here 4711 arrows.",
        "You see here a zork wand.",
        "You miss the foobar.",
        "You see here 31337 rocks.",
        "The blorp turns to flee.",
        "You displace your foobar.",
    ]
    unseen = unseen_positive + unseen_negative
    assert not set(unseen) & set(captions)
    truth = np.array([1.0] * len(unseen_positive) + [0.0] * len(unseen_negative))

    # A higher learning rate and batch 128 than the paper's, so that this fits in ~10 s of CPU.
    classifier = ClassificationReward(lr=2e-3, batch_size=128, background=False)
    classifier.add_labels(labels)
    classifier.update(120)
    classifier.close()
    retrieval = RetrievalReward()
    retrieval.add_labels(labels)

    accuracy = float((classifier.rewards(unseen) == truth).mean())
    assert accuracy >= 0.8
    assert accuracy > float((retrieval.rewards(unseen) == truth).mean())  # 0.5: all zeros
    assert classifier.stats()["oni_rm_val_accuracy"] >= 0.8


# -- gating and the 25k rule ----------------------------------------------------------------------


def test_no_reward_before_the_first_update() -> None:
    ranking = RankingReward()
    for method in (ClassificationReward(threshold=False), ranking):
        assert method.rewards(["You kill the newt!", ""]).tolist() == [0.0, 0.0]
        assert method.stats()["oni_rm_updates"] == 0
    assert ranking.running.count == 0  # scores of an untrained model never count


def test_a_later_label_replaces_the_earlier_one() -> None:
    method = ClassificationReward()
    method.add_labels({"You kill the newt!": 1.0})
    method.add_labels({"You kill the newt!": 0.0})
    method.close()
    assert method.dataset_size() == 1 and method.table == {"You kill the newt!": 0.0}
    *_, targets = method._sample(held_out=is_held_out("You kill the newt!"), n=4)
    assert targets.tolist() == [0.0]


def _labels(prefix: str, label: float, n: int = 10) -> dict[str, float]:
    return {f"{prefix} {i}.": label for i in range(n)}


def test_feedback_thread_trains_on_arrival_then_once_per_appo_update() -> None:
    # Normal priority: the spare thread's schedule is under test, not the machine's idle cycles.
    method = ClassificationReward(
        continuous_after=20, updates_per_arrival=3, priority="normal", floor=0.0
    )
    try:
        method.add_labels(_labels("You kill the newt", 1.0))
        _wait_for(lambda: method.inference_model is not None)  # published after the 3 steps
        method.appo_update()  # below continuous_after the APPO clock buys nothing
        time.sleep(0.3)
        assert method.updates == 3
        method.add_labels(_labels("It's a wall", 0.0))  # 20 labels: the continuous phase
        time.sleep(0.3)
        assert method.updates == 3  # an arrival no longer starts a session
        for expected in range(4, 9):
            method.appo_update()
            _wait_for(lambda: method.updates >= expected)  # noqa: B023 (waited for at once)
        time.sleep(0.3)
        assert method.updates == 8  # the paper's one step per APPO update, no more
    finally:
        method.close()
    assert method._thread is None and method._floor_thread is None
    assert method.wants_annotation("new caption") and not method.wants_annotation("It's a wall 3.")


def test_the_floor_thread_takes_the_steps_the_feedback_thread_does_not() -> None:
    # Continuous from the first labels; after its first step the feedback thread rests ~10^4x as
    # long as it took: from then on only the floor trains.
    method = ClassificationReward(
        continuous_after=10, updates_per_arrival=1, priority="normal", cpu_share=1e-4
    )
    floor_chunk = method.pace.floor_chunk
    try:
        method.add_labels(_labels("You kill the newt", 1.0))
        method.appo_update()
        _wait_for(lambda: method.inference_model is not None)
        for _ in range(80):
            method.appo_update()
        owed = int(method.pace.floor * 81) - 1  # 0.5 step per APPO update, less the first step
        _wait_for(lambda: method.stats()["oni_rm_floor_updates"] >= owed - floor_chunk + 1)
        assert method.stats()["oni_rm_floor_updates"] == method.updates - 1
        # The floor thread was started by the learner's thread and keeps its normal priority.
        assert os.getpriority(os.PRIO_PROCESS, method._floor_thread.native_id) == _own_nice()
        time.sleep(0.3)
        assert method.updates <= 1 + owed  # the floor takes what is owed, not more
    finally:
        method.close()
    with pytest.raises(ValueError, match="floor"):
        ClassificationReward(floor=-1.0)


def test_the_floor_never_waits_for_a_feedback_thread_stuck_mid_step() -> None:
    # On a busy machine the idle-class feedback thread can be descheduled for minutes inside a
    # gradient step; here it blocks there until released. The floor thread must step regardless.
    method = ClassificationReward(continuous_after=10, updates_per_arrival=1, priority="normal")
    stuck, release = threading.Event(), threading.Event()
    gradient = method._gradient

    def slow_in_the_feedback_thread(*args):  # type: ignore[no-untyped-def]
        if threading.current_thread() is method._thread:
            stuck.set()
            release.wait(30)
        return gradient(*args)

    method._gradient = slow_in_the_feedback_thread  # type: ignore[method-assign]
    try:
        method.add_labels(_labels("You kill the newt", 1.0))
        method.appo_update()
        assert stuck.wait(30)
        for _ in range(40):
            method.appo_update()
        _wait_for(lambda: method.stats()["oni_rm_floor_updates"] >= 20 - method.pace.floor_chunk)
        assert method.inference_model is not None  # the floor's steps were published
    finally:
        release.set()
        method.close()


def test_pace_ceiling_is_the_papers_schedule_and_the_floor_a_minimum() -> None:
    pace = Pace(per_arrival=32, floor=0.5, floor_chunk=8)
    assert pace.spare_steps(0, continuous=False) == 0  # nothing arrived
    pace.arrival(0, continuous=False)
    pace.arrival(0, continuous=False)  # merged into the same session, due twice
    assert pace.spare_steps(0, continuous=False) == 32
    assert pace.spare_steps(32, continuous=False) == 0
    # Before the switch the APPO clock buys only the floor: 0.5 a step per update, counted from
    # when counting began, relative to the steps taken by then.
    for _ in range(79):
        assert pace.appo_update(32, continuous=False) == (False, False)
    assert pace.floor_steps(32) == 0  # 39 wanted, 32 taken: less than a chunk
    assert pace.appo_update(32, continuous=False) == (False, True)
    pace.arrival(32, continuous=False)
    assert pace.spare_steps(32, continuous=False) == 0  # owed: the spare thread waits
    assert pace.floor_steps(32) == 8
    assert pace.spare_steps(40, continuous=False) == 32  # caught up: the pending session runs
    # ... and never asks for more than the paper's schedule: 3 arrivals, 96 steps due.
    for _ in range(1000):
        pace.appo_update(72, continuous=False)
    assert pace.floor_steps(72) == 96 - 72
    # Continuous phase: one step per APPO update, a backlog capped at one session.
    for _ in range(3):
        pace.appo_update(96, continuous=True)
    assert pace.spare_steps(96, continuous=True) == 3
    assert pace.spare_steps(99, continuous=True) == 0
    pace.arrival(99, continuous=True)  # labels no longer buy sessions
    assert pace.spare_steps(99, continuous=True) == 0
    for step in range(100):
        pace.appo_update(99 + step, continuous=True)  # the spare thread keeps up meanwhile
    assert pace.spare_steps(199, continuous=True) == 32
    pace.nothing_to_train(199)
    assert pace.floor_steps(199) == 0 and pace.appo_updates == pace.due == 0


def test_a_resumed_run_past_continuous_after_trains_by_the_appo_clock() -> None:
    method = ClassificationReward(background=False)
    method.add_labels({f"You kill the newt {i}!": 1.0 for i in range(30)})
    method.update(1)
    resumed = ClassificationReward(continuous_after=20, priority="normal", floor=0.0)
    try:
        resumed.load_state_dict(method.state_dict())
        assert resumed.inference_model is not None and resumed._thread is not None
        for _ in range(4):
            resumed.appo_update()
        _wait_for(lambda: resumed.updates >= 5)
    finally:
        resumed.close()


def _own_nice() -> int:
    """The niceness of the test's (the learner's) thread: 0 unless the suite itself runs under
    `nice`, which a thread left at normal priority inherits."""
    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())


@pytest.mark.parametrize(
    ("priority", "policy", "nice"),
    [
        ("idle", os.SCHED_IDLE, None),  # None: the learner's own niceness, unchanged
        ("low", os.SCHED_OTHER, 19),
        ("normal", os.SCHED_OTHER, None),
        ("paper", os.SCHED_OTHER, None),  # before the 25k switch: the arrival sessions at normal
    ],
)
def test_the_feedback_thread_runs_at_its_scheduling_priority(
    priority: str, policy: int, nice: int | None
) -> None:
    nice = _own_nice() if nice is None else nice
    method = ClassificationReward(priority=priority, updates_per_arrival=1, cpu_share=0.001)
    try:
        method.add_labels(_labels("You kill the newt", 1.0))
        tid = method._thread.native_id
        _wait_for(
            lambda: (
                os.sched_getscheduler(tid) == policy
                and os.getpriority(os.PRIO_PROCESS, tid) == nice
            )
        )
        # The floor thread and the learner's own thread are never lowered.
        for other in (method._floor_thread.native_id, threading.get_native_id()):
            assert os.sched_getscheduler(other) == os.SCHED_OTHER
            assert os.getpriority(os.PRIO_PROCESS, other) == _own_nice()
    finally:
        method.close()
    with pytest.raises(ValueError, match="priority"):
        ClassificationReward(priority="realtime")


def test_the_paper_schedule_lowers_the_continuous_phase_to_nice_19() -> None:
    method = ClassificationReward(
        continuous_after=20, updates_per_arrival=1, cpu_share=0.01, priority="paper"
    )
    try:
        method.add_labels(_labels("You kill the newt", 1.0))
        _wait_for(lambda: method.inference_model is not None)
        tid = method._thread.native_id
        assert os.getpriority(os.PRIO_PROCESS, tid) == _own_nice()
        method.add_labels(_labels("It's a wall", 0.0))  # 20: continuous
        _wait_for(lambda: os.getpriority(os.PRIO_PROCESS, tid) == 19)
    finally:
        method.close()


def test_a_resting_feedback_thread_skips_arrivals_and_stops_at_once() -> None:
    with pytest.raises(ValueError, match="cpu_share"):
        ClassificationReward(cpu_share=0.0)
    method = ClassificationReward(
        updates_per_arrival=3, cpu_share=0.001, priority="normal", floor=0.0
    )
    try:
        method.add_labels(_labels("You kill the newt", 1.0))
        _wait_for(lambda: method.inference_model is not None)
        # Resting for ~1000x its busy time: a new arrival is merged into a later session.
        method.add_labels(_labels("It's a wall", 0.0))
        time.sleep(0.2)
        assert method.updates == 3
    finally:
        start = time.monotonic()
        method.close()
    assert time.monotonic() - start < 1.0, "close() waited for the rest to end"


def test_ranking_counts_pairs_and_offers_every_caption() -> None:
    method = RankingReward(background=False)
    method.add_pairs([("a", "b", 1), ("b", "c", 0), ("a", "c", 2)])
    method.update(1)
    method.close()
    assert method.dataset_size() == 3 and method.updates == 1
    assert method.wants_annotation("a")
    assert method.rewards(["a", "b", "c"], np.array([2, 1, 1])).shape == (3,)
    assert method._experience == {"a": 2, "b": 1, "c": 1}


# -- the weight swap under concurrency ------------------------------------------------------------


def test_score_cache_scores_each_caption_once_per_model() -> None:
    cache = ScoreCache()
    first, second = CharCNN().eval(), CharCNN().eval()
    captions = ["It's a wall.", "You kill the newt!", "It's a wall."]
    scores = cache.get(first, captions)
    assert torch.allclose(scores, score_captions(first, encode_captions(captions)), atol=1e-6)
    assert sorted(cache.scores) == ["It's a wall.", "You kill the newt!"]
    cache.scores["It's a wall."] = 42.0  # a cached score is served, not recomputed
    assert cache.get(first, ["It's a wall."]).item() == 42.0
    assert cache.get(second, ["It's a wall."]).item() != 42.0  # a new model starts afresh


def test_a_warmed_cache_serves_the_new_model_without_a_forward_pass(monkeypatch) -> None:
    cache = ScoreCache()
    first, second = CharCNN().eval(), CharCNN().eval()
    captions = ["It's a wall.", "You kill the newt!"]
    cache.get(first, captions)
    cache.warm(second)  # the feedback thread, before publishing ``second``
    scored: list[int] = []
    real = reward_model.score_captions
    monkeypatch.setattr(
        reward_model, "score_captions", lambda m, x: scored.append(len(x)) or real(m, x)
    )
    scores = cache.get(second, [*captions, "A new caption."])
    assert scored == [1]  # only the caption the previous model had not been asked about
    expected = score_captions(second, encode_captions([*captions, "A new caption."]))
    assert torch.allclose(scores, expected, atol=1e-6)
    assert cache.get(first, captions) is not None and scored == [1, 2]  # warmed for second only


def test_the_blank_message_always_trains_and_is_not_paid_once_learned() -> None:
    """crc32 of nothing is 0: by the hash alone the blank message, the caption the agent sees
    most, would always be held out, never taught, and scored by extrapolation."""
    assert not is_held_out("") and not is_held_out("", "")
    kills = {f"You kill the newt {i}!": 1.0 for i in range(24)}
    method = ClassificationReward(lr=1e-3, background=False, batch_size=32)
    method.add_labels({**kills, "": 0.0, **{f"It's a wall {i}.": 0.0 for i in range(24)}})
    assert "" in method._splits[0].rows
    method.update(150)
    assert method.rewards([""]).tolist() == [0.0]
    method.close()


def _blank_shares(sampling: str, seen_before_labels: bool) -> tuple[float, float, float]:
    """(the blank message's share of a training batch, its share of the training captions, its
    share of their occurrences), the blank being 40% of the experience and one caption of 100
    (about 90 of which train; the rest are held out)."""
    captions = ["", *(f"You see here {i} gold pieces." for i in range(99))]
    occurrences = np.array([66] + [1] * 99)  # 66 of 165 occurrences: 40%
    method = ClassificationReward(background=False, sampling=sampling)
    if seen_before_labels:  # the learner scores captions before their labels arrive
        method.rewards(captions, occurrences)
    method.add_labels(dict.fromkeys(captions, 0.0))
    if not seen_before_labels:
        method.rewards(captions, occurrences)
    train = method._splits[0]
    # A batch is at most one row per training caption: pool 100 of them.
    x = torch.cat([captions[rows] for captions, rows, _ in
                   (method._sample(held_out=False, n=256) for _ in range(100))])  # fmt: skip
    method.close()
    drawn = float((x == train.x.data[train.rows[""]]).all(dim=1).float().mean())
    return drawn, 1 / train.x.size, 66 / (66 + train.x.size - 1)


@pytest.mark.parametrize("seen_before_labels", [True, False])
def test_classification_batches_keep_the_experience_share_of_a_frequent_caption(
    seen_before_labels: bool,
) -> None:
    """Uniform over captions (the authors' loader), the blank is one training row in ~90
    whatever its frequency; by occurrence it keeps its share of the experience; mixed, half of
    each."""
    for sampling, by_occurrence in {"captions": 0.0, "occurrences": 1.0, "mixed": 0.5}.items():
        drawn, of_captions, of_occurrences = _blank_shares(sampling, seen_before_labels)
        expected = by_occurrence * of_occurrences + (1 - by_occurrence) * of_captions
        assert drawn == pytest.approx(expected, abs=0.02), sampling


def test_classification_occurrences_survive_a_resume_and_validation_stays_uniform() -> None:
    method = ClassificationReward(background=False, batch_size=32, sampling="mixed")
    labels = {f"You kill the newt {i}!": float(i % 3 == 0) for i in range(40)}
    method.add_labels(labels)
    method.rewards(list(labels), np.arange(1, 41))
    method.update(2)
    resumed = ClassificationReward(background=False, batch_size=32, sampling="mixed", seed=1)
    resumed.load_state_dict(method.state_dict())
    for a, b in zip(method._splits, resumed._splits, strict=True):
        assert torch.equal(a.seen.data, b.seen.data)
    method.update(1)
    resumed.update(1)
    _assert_same_models(method.train_model, resumed.train_model)
    held_out = method._splits[1]
    if held_out.x.size:  # validation draws distinct captions, never by occurrence
        x, *_ = method._sample(held_out=True, n=512)
        assert len({bytes(row.tolist()) for row in x}) == len(x) == held_out.x.size
    method.close()
    resumed.close()


def test_the_default_sampling_is_mixed_and_the_authors_keeps_no_experience() -> None:
    # The departure (docs/trainer.md): the run's and the class's default alike.
    (option,) = (o for o in REWARD_OPTIONS if o.name == "class_sampling")
    assert option.default == "mixed"
    default = ClassificationReward(background=False)
    assert default.by_occurrence == 0.5 and default.counts_experience
    default.close()
    method = ClassificationReward(background=False, sampling="captions")
    method.add_labels({"It's a wall.": 0.0})
    method.rewards(["It's a wall."], np.array([5]))
    assert method._experience == {} and not method._splits[0].seen.data.any()
    with pytest.raises(ValueError, match="sampling"):
        ClassificationReward(background=False, sampling="unique")
    method.close()


def test_scores_added_to_a_warmed_cache_are_served_up_to_its_size() -> None:
    cache = ScoreCache(max_size=3, warm_size=1)
    old, new, newer = CharCNN().eval(), CharCNN().eval(), CharCNN().eval()
    cache.get(old, ["a", "b"])
    cache.warm(new)  # the window holds "b" only
    cache.extend_warmed(new, {"b": 0.0, "x": 1.0, "y": 2.0, "z": 3.0})  # room for two more
    assert cache.get(new, ["b", "x", "y"]).tolist()[1:] == [1.0, 2.0]
    assert "z" not in cache.scores  # over max_size, the cache would be dropped on the next get
    cache.warm(newer)
    cache.extend_warmed(new, {"w": 4.0})  # a model no longer warmed gains nothing
    assert cache.get(newer, ["w"]).item() != 4.0


def test_ranking_hands_the_cache_its_experience_scores_from_before_the_warm_window(
    monkeypatch,
) -> None:
    """A publish scores every caption of the experience for its statistics; the ones the cache's
    window did not hold are not scored a second time by the learner."""
    method = RankingReward(background=False)
    method._scores.warm_size = 2
    method.add_pairs([("a", "b", 1)] * 20)
    method.update(1)
    stream = [f"You kill the newt! {i}" for i in range(6)]
    method.rewards(stream, np.arange(1, 7))
    method.update(1)  # publishes: the window warms 2 captions, the statistics need all 6
    scored: list[int] = []
    real = reward_model.score_captions
    monkeypatch.setattr(
        reward_model, "score_captions", lambda m, x: scored.append(len(x)) or real(m, x)
    )
    paid = method.rewards(stream, np.arange(1, 7))
    assert scored == [] and paid.shape == (6,)
    method.close()


def test_rewards_never_see_a_mix_of_weights() -> None:
    method = ClassificationReward(threshold=False, lr=1e-3, background=False)
    method.add_labels({f"You kill the newt {i}!": float(i % 2) for i in range(16)})
    method.update(1)
    probes = ["You kill the newt 3!", "It's a wall.", "$ - 7 gold pieces.", ""]
    published = [method.inference_model]
    outputs: list[np.ndarray] = []
    errors: list[BaseException] = []
    stop = threading.Event()

    def train() -> None:
        try:
            while not stop.is_set():
                method.update(1)
                published.append(method.inference_model)  # only this thread publishes
        except BaseException as error:
            errors.append(error)

    trainer = threading.Thread(target=train)
    trainer.start()
    try:
        # Until the weights have changed under it many times (scores are cached per model, so
        # a call is cheap unless a new model was published since the last one).
        while len(published) < 15 and len(outputs) < 100_000:
            outputs.append(method.rewards(probes))
    finally:
        stop.set()
        trainer.join()
    method.close()
    assert not errors

    x = encode_captions(probes)
    with torch.inference_mode():
        candidates = np.stack([torch.sigmoid(model(x)).numpy() for model in published])
    assert len(np.unique(candidates.round(6), axis=0)) > 10  # the weights did change under it
    distance = np.abs(np.stack(outputs)[:, None, :] - candidates[None]).max(axis=2).min(axis=1)
    assert distance.max() < 1e-6


# -- checkpoints ----------------------------------------------------------------------------------


def _assert_same_models(a: torch.nn.Module, b: torch.nn.Module) -> None:
    for pa, pb in zip(a.state_dict().values(), b.state_dict().values(), strict=True):
        assert torch.equal(pa, pb)


def test_classification_state_dict_round_trip() -> None:
    method = ClassificationReward(background=False, batch_size=32)
    method.add_labels({f"You kill the newt {i}!": float(i % 3 == 0) for i in range(40)})
    method.update(3)
    resumed = ClassificationReward(background=False, batch_size=32, seed=1)
    resumed.load_state_dict(method.state_dict())
    captions = ["You kill the newt 5!", "unseen"]
    assert resumed.updates == 3 and resumed.table == method.table
    np.testing.assert_array_equal(resumed.rewards(captions), method.rewards(captions))
    # Weights, Adam moments and the batch sampler all resume: the next step is the same.
    method.update(1)
    resumed.update(1)
    _assert_same_models(method.train_model, resumed.train_model)
    method.close()
    resumed.close()


def test_a_checkpoint_never_waits_for_a_gradient_step() -> None:
    method = ClassificationReward(background=False, batch_size=8)
    method.add_labels({f"You kill the newt {i}!": 1.0 for i in range(20)})
    method.update(2)
    taken: list[dict] = []
    with method._model_lock:  # a step in progress on a thread that is not being scheduled
        reader = threading.Thread(target=lambda: taken.append(method.state_dict()))
        reader.start()
        reader.join(timeout=5)
        assert not reader.is_alive(), "state_dict() waited for the model lock"
    (state,) = taken
    assert state["updates"] == 2 and len(state["table"]) == 20  # the last finished step's state
    method.close()


def test_ranking_state_dict_round_trip() -> None:
    method = RankingReward(background=False, batch_size=8)
    method.add_pairs([(f"c{i}", f"c{i + 1}", i % 3) for i in range(30)])
    method.update(2)
    method.rewards(["c1", "c2", "c3"])
    resumed = RankingReward(background=False, batch_size=8, seed=1)
    resumed.load_state_dict(method.state_dict())
    assert resumed.dataset_size() == 30 and resumed.running == method.running
    assert resumed._experience == method._experience == {"c1": 1, "c2": 1, "c3": 1}
    np.testing.assert_array_equal(resumed.rewards(["c4", "c9"]), method.rewards(["c4", "c9"]))
    method.update(1)
    resumed.update(1)
    _assert_same_models(method.train_model, resumed.train_model)
    method.close()
    resumed.close()
