"""ONI-ranking (paper §3.2): a Bradley-Terry reward model fitted to the LLM's pair preferences.

    P(a > b) = sigmoid(r(a) - r(b))            r: the char-CNN of char_cnn.py
    L = BCE(r(a) - r(b), t)                    t = 1 (a preferred), 0 (b preferred), 1/2 (tie)
    z(c) = (r(c) - mu) / sigma                 mu, sigma: mean and std of r over the experience
    r_int(c) = 1[z(c) > nu] * z(c)             nu = Phi^-1(quantile); quantile 0.5 gives nu = 0

Adam, lr 1e-5, batch 256 pairs. With a tie the loss is the average of both log-likelihoods, the
paper's uniform target. mu and sigma are "computed over the experience" (paper §3.2), the paper's
replacement for Motif's statistics of a fixed dataset; the reference code computes them but then
rewards the raw r(c) (the paper, and this module, apply them). Which scores they are taken of is
our choice (``norm``, docs/rewards.md):

- "experience" (default): the scores of the model that pays, over every caption occurrence the
  learner has scored (a histogram of the experience, each caption weighted by its occurrences, so
  the blank message weighs as much as the agent sees it). They are computed when a model is
  published, from the scores the cache warms for it anyway. Bradley-Terry fits only score
  differences, so a learning model's scores drift as a whole; statistics of the paying model's
  own scores follow that drift exactly, and z has mean 0 and std 1 over the experience.
- "running": the authors' reading, a running mean and std of every score paid so far, each
  rewards() call's scores weighted by their occurrences. Its count only grows (the reference
  notes list that as a defect), so it mixes every earlier model's scores and lags the drift: a
  500k-step run paid 24-100% of all captions from 200k steps, the current scores having drifted
  above the mean of the old ones (docs/benchmarks.md).

What a model at chance pays (our choice, docs/rewards.md): nothing. z divides by sigma, so a model
whose scores differ only by initialisation noise would pay a quarter of all captions in full (seen
in a 150k-step run whose loss never left ln 2). r_int = 0 until the held-out pairs show the model
ranks better than chance (``oni_rm_learned``: a one-sided exact binomial test at p < 0.01
against a coin flip on the decided held-out pairs, reward_model.validation_metrics), and again
whenever a validation finds it no better. Validation ranks the distinct held-out pairs that have
a preference (``_DecidedPairs`` says why ties are left out); its loss is then against ln 2, a
model at chance. Before the first update nothing is published (reward_model.py says why).

wants_annotation is True for every caption: the learner then offers every caption with its
occurrence count, so the annotator's pair sampler keeps the captions' natural frequency, which the
paper's ablation shows ranking needs (the deduplicated caption list fails to learn).
"""

import weakref
from dataclasses import asdict
from statistics import NormalDist
from typing import Any

import numpy as np
import torch

from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.composite import MESSAGE_BYTES
from trainer.rewards.normalisation import NORMALISATIONS, RunningMeanStd, ranking_reward
from trainer.rewards.reward_model import (
    GrowingTensor,
    OnlineRewardModel,
    distinct_rows,
    is_held_out,
    score_captions,
)

# P(a > b) for the add_pairs preference codes: 0 tie, 1 a preferred, 2 b preferred.
PREFERENCE_TARGET = {0: 0.5, 1: 1.0, 2: 0.0}


def bradley_terry(scores: torch.Tensor, pairs: torch.Tensor) -> torch.Tensor:
    """r(a) - r(b) for each row (a, b) of ``pairs``, indices of the captions whose ``scores``
    r(c) are given: the logit of P(a > b)."""
    return scores[pairs[:, 0]] - scores[pairs[:, 1]]


def bradley_terry_logits(model: CharCNN, x: torch.Tensor, pairs: torch.Tensor) -> torch.Tensor:
    """bradley_terry of the encoded captions ``x``, each scored once by ``model``."""
    return bradley_terry(model(x), pairs)


class _Pairs:
    """One split of the pairs: row indices of (a, b) into the caption store, and t = P(a > b)."""

    def __init__(self) -> None:
        self.pairs = GrowingTensor((2,), torch.int64)
        self.targets = GrowingTensor((), torch.float32)

    def append(self, pairs: torch.Tensor, targets: torch.Tensor) -> None:
        self.pairs.append(pairs)
        self.targets.append(targets)


class _DecidedPairs(_Pairs):
    """What validation ranks: each held-out pair with a preference, once (either order).

    A tie says nothing about ranking (its best loss is ln 2 whatever the model knows), and with
    scripted or LLM labels most pairs of the natural distribution are ties: a 512-pair held-out
    sample of a 500k-step run held fewer decided pairs than the verdict needs, so the gate never
    opened. A pair drawn again is one piece of evidence, not several: the binomial test of
    reward_model.validation_metrics assumes independent examples."""

    def __init__(self) -> None:
        super().__init__()
        self._keys: set[tuple[int, int]] = set()

    def add(self, rows: list[tuple[int, int]] | list[list[int]], targets: list[float]) -> None:
        new = []
        for (a, b), target in zip(rows, targets, strict=True):
            key = (min(a, b), max(a, b))
            if target == 0.5 or key in self._keys:
                continue
            self._keys.add(key)
            # Each pair in an order of its own, not the order it first came in, so that a
            # constant answer is right half the time whatever the arrivals (RankingReward.chance).
            if (a, b) != (key if hash(key) & 1 else key[::-1]):
                a, b, target = b, a, 1.0 - target
            new.append((a, b, target))
        if new:
            self.append(
                torch.tensor([(a, b) for a, b, _ in new], dtype=torch.int64),
                torch.tensor([t for *_, t in new], dtype=torch.float32),
            )


class RankingReward(OnlineRewardModel):
    name = "ranking"
    # Each validation pair's order is a coin flip (_DecidedPairs), so a constant answer is right
    # half the time in expectation; a small sample's majority share (5 of 8 pairs, say) is not
    # the chance a model must beat, and would hold a verdict back that 8 of 8 right deserves.
    chance = 0.5

    def __init__(
        self, nu_quantile: float = 0.5, lr: float = 1e-5, norm: str = "experience", **kwargs: Any
    ) -> None:
        """norm: one of NORMALISATIONS. kwargs go to OnlineRewardModel; its continuous_after
        counts pairs here."""
        if norm not in NORMALISATIONS:
            raise ValueError(f"norm must be one of {NORMALISATIONS}, not {norm!r}")
        super().__init__(lr=lr, **kwargs)
        self.nu = NormalDist().inv_cdf(nu_quantile)
        self.norm = norm
        self.running = RunningMeanStd()  # "running": every score paid so far
        # "experience": each published model's statistics over the experience's occurrences.
        self.counts_experience = norm == "experience"
        self._statistics: weakref.WeakKeyDictionary[CharCNN, RunningMeanStd] = (
            weakref.WeakKeyDictionary()
        )
        self._paid_by = RunningMeanStd()  # the statistics the last rewards() call used
        self._rows: dict[str, int] = {}  # caption -> row of _x; insertion order is row order
        self._x = GrowingTensor((MESSAGE_BYTES,), torch.uint8)
        self._splits = (_Pairs(), _Pairs())  # (train, held out)
        self._validation = _DecidedPairs()

    def wants_annotation(self, caption: str) -> bool:
        return True

    def _prepare(self, model: CharCNN, warmed: dict[str, float]) -> None:
        if self.norm != "experience":
            return
        with self._experience_lock:
            experience = dict(self._experience)
        if not experience:
            return  # nothing scored yet: this model pays nothing (_reward)
        missing = [c for c in experience if c not in warmed]  # seen before the cache's window
        scored = dict(warmed)
        if missing:
            scores = score_captions(model, encode_captions(missing)).tolist()
            scored.update(zip(missing, scores, strict=True))
            # The learner would score them again on a miss: hand the cache the most frequent.
            missing.sort(key=experience.__getitem__, reverse=True)
            self._scores.extend_warmed(model, {c: scored[c] for c in missing})
        statistics = RunningMeanStd()
        statistics.update(
            np.array([scored[c] for c in experience], dtype=np.float64),
            np.fromiter(experience.values(), dtype=np.float64, count=len(experience)),
        )
        self._statistics[model] = statistics

    def add_pairs(self, pairs: list[tuple[str, str, int]]) -> None:
        with self._data_lock:
            self._add_captions([c for a, b, _ in pairs for c in (a, b)])
            for held_out, split in enumerate(self._splits):
                chosen = [(a, b, p) for a, b, p in pairs if is_held_out(a, b) == held_out]
                rows = [(self._rows[a], self._rows[b]) for a, b, _ in chosen]
                targets = [PREFERENCE_TARGET[p] for *_, p in chosen]
                split.append(
                    torch.tensor(rows, dtype=torch.int64).reshape(-1, 2),
                    torch.tensor(targets, dtype=torch.float32),
                )
                if held_out:
                    self._validation.add(rows, targets)
        self._examples_arrived()

    def _add_captions(self, captions: list[str]) -> None:
        new = list(dict.fromkeys(c for c in captions if c not in self._rows))
        self._rows.update((c, self._x.size + i) for i, c in enumerate(new))
        self._x.append(encode_captions(new))

    def dataset_size(self) -> int:
        return sum(split.pairs.size for split in self._splits)

    def stats(self) -> dict[str, float]:
        return {
            **super().stats(),
            "oni_pairs": float(self.dataset_size()),
            "oni_rm_norm_mean": self._paid_by.mean,
            "oni_rm_norm_std": self._paid_by.std,
        }

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        with self._data_lock:
            state["captions"] = list(self._rows)
            state["pairs"] = [split.pairs.data.clone() for split in self._splits]
            state["targets"] = [split.targets.data.clone() for split in self._splits]
        return {**state, "running": asdict(self.running)}

    def _load_examples(self, state: dict[str, Any]) -> None:
        self._rows, self._x = {}, GrowingTensor((MESSAGE_BYTES,), torch.uint8)
        self._add_captions(state["captions"])
        self._splits = (_Pairs(), _Pairs())
        for split, pairs, targets in zip(
            self._splits, state["pairs"], state["targets"], strict=True
        ):
            split.append(pairs, targets)
        self._validation = _DecidedPairs()
        self._validation.add(state["pairs"][1].tolist(), state["targets"][1].tolist())
        self.running = RunningMeanStd(**state["running"])

    def _sample(self, held_out: bool, n: int) -> tuple[torch.Tensor, ...] | None:
        split = self._validation if held_out else self._splits[0]
        if split.pairs.size == 0:
            return None
        drawn = self._draw(split.pairs.size, n, replace=not held_out)
        return (*distinct_rows(self._x.data, split.pairs.data[drawn]), split.targets.data[drawn])

    def _logits_of(self, scores: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        return bradley_terry(scores, index)

    def _reward(
        self, model: CharCNN, scores: torch.Tensor, occurrences: np.ndarray | None
    ) -> np.ndarray:
        values = scores.double().numpy()
        if self.norm == "running":
            self.running.update(values, occurrences)
            statistics: RunningMeanStd | None = self.running
        else:
            # None only for a model published before the learner had scored any caption.
            statistics = self._statistics.get(model)
        if statistics is None:
            return np.zeros(len(values), dtype=np.float32)
        self._paid_by = statistics
        if not self._metrics.get("oni_rm_learned"):
            return np.zeros(len(values), dtype=np.float32)
        return ranking_reward(values, statistics, self.nu)
