"""ONI-ranking (paper §3.2): a Bradley-Terry reward model fitted to the LLM's pair preferences.

    P(a > b) = sigmoid(r(a) - r(b))            r: the char-CNN of char_cnn.py
    L = BCE(r(a) - r(b), t)                    t = 1 (a preferred), 0 (b preferred), 1/2 (tie)
    z(c) = (r(c) - mu) / sigma                 mu, sigma: running mean and std of r over experience
    r_int(c) = 1[z(c) > nu] * z(c)             nu = Phi^-1(quantile); quantile 0.5 gives nu = 0

Adam, lr 1e-5, batch 256 pairs. With a tie the loss is the average of both log-likelihoods, the
paper's uniform target. mu and sigma are "computed over the experience" (paper §3.2): every
rewards() call updates them with its captions' scores, each weighted by how often the caption
occurs in the learner's batch, so the blank message weighs as much as the agent sees it. They are
the paper's replacement for Motif's statistics of a fixed dataset; the reference code computes
them but then rewards the raw r(c) (the paper, and this module, apply them).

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

from dataclasses import asdict, dataclass
from statistics import NormalDist
from typing import Any

import numpy as np
import torch

from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.composite import MESSAGE_BYTES
from trainer.rewards.reward_model import GrowingTensor, OnlineRewardModel, is_held_out

# P(a > b) for the add_pairs preference codes: 0 tie, 1 a preferred, 2 b preferred.
PREFERENCE_TARGET = {0: 0.5, 1: 1.0, 2: 0.0}


@dataclass
class RunningMeanStd:
    """Mean and (population) std of all values seen, by the parallel form of Welford's update."""

    count: float = 0.0
    mean: float = 0.0
    m2: float = 0.0

    def update(
        self, values: np.ndarray, weights: np.ndarray | None = None, window: float = 0.0
    ) -> None:
        """Take in ``values``, each counted ``weights`` times (default once). ``window`` > 0: the
        statistics forget, so that they describe about the last ``window`` values (what came
        before keeps its mean and variance but is weighed as ``window - n`` values, at least 0)."""
        w = np.ones_like(values, dtype=np.float64) if weights is None else weights.astype(float)
        n = float(w.sum())
        if n == 0:
            return
        if window > 0 and self.count > 0 and self.count + n > window:
            kept = max(window - n, 0.0)
            self.m2 *= kept / self.count
            self.count = kept
        batch_mean = float((w * values).sum() / n)
        total = self.count + n
        delta = batch_mean - self.mean
        self.m2 += float((w * (values - batch_mean) ** 2).sum()) + delta**2 * self.count * n / total
        self.mean += delta * n / total
        self.count = total

    @property
    def std(self) -> float:
        # The epsilon keeps z finite while every score seen is the same.
        return float(np.sqrt(self.m2 / max(self.count, 1.0) + 1e-8))


def ranking_reward(scores: np.ndarray, running: RunningMeanStd, nu: float) -> np.ndarray:
    z = (scores - running.mean) / running.std
    return np.where(z > nu, z, 0.0).astype(np.float32)


def bradley_terry_logits(model: CharCNN, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """r(a) - r(b) for encoded caption pairs: the logit of P(a > b)."""
    r = model(torch.cat([a, b]))  # one forward pass for both sides
    return r[: len(a)] - r[len(a) :]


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
        self, nu_quantile: float = 0.5, lr: float = 1e-5, norm_window: float = 0.0, **kwargs: Any
    ) -> None:
        """norm_window: RunningMeanStd.update's window, in caption occurrences (0: all of the
        experience). kwargs go to OnlineRewardModel; its continuous_after counts pairs here."""
        super().__init__(lr=lr, **kwargs)
        self.nu = NormalDist().inv_cdf(nu_quantile)
        self.norm_window = norm_window
        self.running = RunningMeanStd()
        self._rows: dict[str, int] = {}  # caption -> row of _x; insertion order is row order
        self._x = GrowingTensor((MESSAGE_BYTES,), torch.uint8)
        self._splits = (_Pairs(), _Pairs())  # (train, held out)
        self._validation = _DecidedPairs()

    def wants_annotation(self, caption: str) -> bool:
        return True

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
            "oni_rm_running_mean": self.running.mean,
            "oni_rm_running_std": self.running.std,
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
        pairs = split.pairs.data[drawn]
        return self._x.data[pairs[:, 0]], self._x.data[pairs[:, 1]], split.targets.data[drawn]

    def _logits(self, model: CharCNN, inputs: tuple[torch.Tensor, ...]) -> torch.Tensor:
        return bradley_terry_logits(model, *inputs)

    def _reward(self, scores: torch.Tensor, occurrences: np.ndarray | None) -> np.ndarray:
        values = scores.double().numpy()
        self.running.update(values, occurrences, self.norm_window)
        if not self._metrics.get("oni_rm_learned"):
            return np.zeros(len(values), dtype=np.float32)
        return ranking_reward(values, self.running, self.nu)
