"""Extrinsic reward only: r_int(c) = 0 for every caption, nothing is annotated."""

import numpy as np

from trainer.rewards.table import LabelTable


class NoIntrinsicReward(LabelTable):
    name = "none"

    def rewards(self, captions: list[str], occurrences: np.ndarray | None = None) -> np.ndarray:
        return np.zeros(len(captions), dtype=np.float32)

    def wants_annotation(self, caption: str) -> bool:
        return False
