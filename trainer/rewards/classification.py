"""ONI-classification (paper §3.2): a classifier distilled from the LLM's per-caption labels.

    P(y = 1 | c) = sigmoid(f(c))               f: the char-CNN of char_cnn.py
    L = BCE(f(c), y(c))                        y in {0, 1}, or a soft label in [0, 1]
    r_int(c) = 1[P(y = 1 | c) > eta]           eta = 0.5 in the paper
    r_int(c) = P(y = 1 | c)                    threshold=False (the appendix's "no eta" ablation)

Adam, lr 1e-4, batch 256, half of it drawn uniformly over the labelled captions (the authors'
shuffled loader over one row per caption, which ``sampling="captions"`` is alone) and half by
the captions' occurrences in the learner's batches (the experience; ``sampling="mixed"``, the
default), as ranking's pairs keep the captions' natural frequency. Drawn uniformly, the blank
message (the caption the agent sees most) is one row in thousands, and a model that learns
"short is helpful" from the rule's short positives pays it (docs/rewards.md).

Every caption, labelled or not, is rewarded by the model (as in the reference code); the hash
table says what still needs annotating and keeps the labels in the checkpoint, from which the
training set is rebuilt on load. A later label for a caption (a human correction) replaces the
earlier one in the table and in the training set alike. r_int = 0 until the first update has
finished (reward_model.py says why).
"""

from typing import Any

import numpy as np
import torch

from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.composite import MESSAGE_BYTES
from trainer.rewards.reward_model import (
    GrowingTensor,
    OnlineRewardModel,
    distinct_rows,
    is_held_out,
)
from trainer.rewards.sampling import DEFAULT_SAMPLING, SAMPLINGS


def classification_reward(logits: torch.Tensor, eta: float, threshold: bool) -> np.ndarray:
    p = torch.sigmoid(logits)
    return ((p > eta).float() if threshold else p).numpy().astype(np.float32)


class _LabelledCaptions:
    """One split of the training set: encoded captions, their labels and their occurrences in
    the experience, one row per caption."""

    def __init__(self) -> None:
        self.rows: dict[str, int] = {}
        self.x = GrowingTensor((MESSAGE_BYTES,), torch.uint8)
        self.y = GrowingTensor((), torch.float32)
        self.seen = GrowingTensor((), torch.float64)

    def put(self, labels: dict[str, float], experience: dict[str, float]) -> None:
        new = [c for c in labels if c not in self.rows]
        for caption, label in labels.items():
            if caption in self.rows:
                self.y.data[self.rows[caption]] = label
        self.rows.update((c, self.x.size + i) for i, c in enumerate(new))
        self.x.append(encode_captions(new))
        self.y.append(torch.tensor([labels[c] for c in new], dtype=torch.float32))
        self.seen.append(torch.tensor([experience.get(c, 0.0) for c in new], dtype=torch.float64))

    def saw(self, captions: list[str], counts: list[int]) -> None:
        known = [(self.rows[c], n) for c, n in zip(captions, counts, strict=True) if c in self.rows]
        if known:
            rows, ns = zip(*known, strict=True)
            self.seen.data.index_add_(0, torch.tensor(rows), torch.tensor(ns, dtype=torch.float64))


class ClassificationReward(OnlineRewardModel):
    name = "classification"

    def __init__(
        self,
        eta: float = 0.5,
        threshold: bool = True,
        lr: float = 1e-4,
        sampling: str = DEFAULT_SAMPLING,
        **kwargs: Any,
    ) -> None:
        """sampling: one of SAMPLINGS. kwargs: continuous_after, updates_per_arrival,
        batch_size, ... (OnlineRewardModel)."""
        if sampling not in SAMPLINGS:
            raise ValueError(f"sampling must be one of {tuple(SAMPLINGS)}, not {sampling!r}")
        super().__init__(lr=lr, **kwargs)
        self.eta = eta
        self.threshold = threshold
        self.decision_prob = eta
        self.by_occurrence = SAMPLINGS[sampling]
        self.counts_experience = self.by_occurrence > 0
        self._splits = (_LabelledCaptions(), _LabelledCaptions())  # (train, held out)

    def add_labels(self, labels: dict[str, float]) -> None:
        with self._data_lock:
            super().add_labels(labels)
            self._put(labels)
        self._examples_arrived()

    def _put(self, labels: dict[str, float]) -> None:
        train = {c: y for c, y in labels.items() if not is_held_out(c)}
        with self._experience_lock:
            experience = {c: self._experience[c] for c in train if c in self._experience}
        self._splits[0].put(train, experience)
        self._splits[1].put({c: y for c, y in labels.items() if c not in train}, {})

    def _experienced(self, captions: list[str], counts: list[int]) -> None:
        with self._data_lock:  # the rows' occurrences and the experience move together
            super()._experienced(captions, counts)
            self._splits[0].saw(captions, counts)

    def dataset_size(self) -> int:
        return len(self.table)

    def _load_examples(self, state: dict[str, Any]) -> None:
        self._splits = (_LabelledCaptions(), _LabelledCaptions())
        self._put(self.table)

    def _sample(self, held_out: bool, n: int) -> tuple[torch.Tensor, ...] | None:
        split = self._splits[held_out]
        size = split.x.size
        if size == 0:
            return None
        if held_out:  # distinct captions, whatever the training batches' sampling
            rows = self._draw(size, n, replace=False)
        else:
            weights = split.seen.data
            # The authors' sampling never scans the weights (a step's one pass over every row).
            by_occurrence = self.by_occurrence and bool(weights.any())
            k = round(min(n, size) * self.by_occurrence) if by_occurrence else 0
            rows = torch.cat([
                torch.multinomial(weights, k, replacement=True, generator=self._rng),
                self._draw(size, min(n, size) - k),
            ]) if k else self._draw(size, n)  # fmt: skip
        return (*distinct_rows(split.x.data, rows), split.y.data[rows])

    def _logits_of(self, scores: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        return scores[index]

    def _reward(
        self, model: CharCNN, scores: torch.Tensor, occurrences: np.ndarray | None
    ) -> np.ndarray:
        return classification_reward(scores, self.eta, self.threshold)
