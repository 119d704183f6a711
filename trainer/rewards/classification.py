"""ONI-classification (paper §3.2): a classifier distilled from the LLM's per-caption labels.

    P(y = 1 | c) = sigmoid(f(c))               f: the char-CNN of char_cnn.py
    L = BCE(f(c), y(c))                        y in {0, 1}, or a soft label in [0, 1]
    r_int(c) = 1[P(y = 1 | c) > eta]           eta = 0.5 in the paper
    r_int(c) = P(y = 1 | c)                    threshold=False (the appendix's "no eta" ablation)

Adam, lr 1e-4, batch 256. Every caption, labelled or not, is rewarded by the model (as in the
reference code); the hash table says what still needs annotating and keeps the labels in the
checkpoint, from which the training set is rebuilt on load. A later label for a caption (a human
correction) replaces the earlier one in the table and in the training set alike. r_int = 0 until
the first update has finished (reward_model.py says why).
"""

from typing import Any

import numpy as np
import torch

from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.composite import MESSAGE_BYTES
from trainer.rewards.reward_model import GrowingTensor, OnlineRewardModel, is_held_out


def classification_reward(logits: torch.Tensor, eta: float, threshold: bool) -> np.ndarray:
    p = torch.sigmoid(logits)
    return ((p > eta).float() if threshold else p).numpy().astype(np.float32)


class _LabelledCaptions:
    """One split of the training set: encoded captions and their labels, one row per caption."""

    def __init__(self) -> None:
        self.rows: dict[str, int] = {}
        self.x = GrowingTensor((MESSAGE_BYTES,), torch.uint8)
        self.y = GrowingTensor((), torch.float32)

    def put(self, labels: dict[str, float]) -> None:
        new = [c for c in labels if c not in self.rows]
        for caption, label in labels.items():
            if caption in self.rows:
                self.y.data[self.rows[caption]] = label
        self.rows.update((c, self.x.size + i) for i, c in enumerate(new))
        self.x.append(encode_captions(new))
        self.y.append(torch.tensor([labels[c] for c in new], dtype=torch.float32))


class ClassificationReward(OnlineRewardModel):
    name = "classification"

    def __init__(
        self, eta: float = 0.5, threshold: bool = True, lr: float = 1e-4, **kwargs: Any
    ) -> None:
        """kwargs: continuous_after, updates_per_arrival, batch_size, ... (OnlineRewardModel)."""
        super().__init__(lr=lr, **kwargs)
        self.eta = eta
        self.threshold = threshold
        self.decision_prob = eta
        self._splits = (_LabelledCaptions(), _LabelledCaptions())  # (train, held out)

    def add_labels(self, labels: dict[str, float]) -> None:
        with self._data_lock:
            super().add_labels(labels)
            self._put(labels)
        self._examples_arrived()

    def _put(self, labels: dict[str, float]) -> None:
        train = {c: y for c, y in labels.items() if not is_held_out(c)}
        self._splits[0].put(train)
        self._splits[1].put({c: y for c, y in labels.items() if c not in train})

    def dataset_size(self) -> int:
        return len(self.table)

    def _load_examples(self, state: dict[str, Any]) -> None:
        self._splits = (_LabelledCaptions(), _LabelledCaptions())
        self._put(self.table)

    def _sample(self, held_out: bool, n: int) -> tuple[torch.Tensor, ...] | None:
        split = self._splits[held_out]
        if split.x.size == 0:
            return None
        rows = self._draw(split.x.size, n, replace=not held_out)
        return split.x.data[rows], split.y.data[rows]

    def _logits(self, model: CharCNN, inputs: tuple[torch.Tensor, ...]) -> torch.Tensor:
        return model(inputs[0])

    def _reward(
        self, model: CharCNN, scores: torch.Tensor, occurrences: np.ndarray | None
    ) -> np.ndarray:
        return classification_reward(scores, self.eta, self.threshold)
