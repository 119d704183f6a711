"""Extrinsic reward only: r_int(c) = 0 for every caption, nothing is annotated."""

from typing import Any

import numpy as np


class NoIntrinsicReward:
    name = "none"

    def rewards(self, captions: list[str]) -> np.ndarray:
        return np.zeros(len(captions), dtype=np.float32)

    def add_labels(self, labels: dict[str, float]) -> None:
        pass

    def wants_annotation(self, caption: str) -> bool:
        return False

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass
