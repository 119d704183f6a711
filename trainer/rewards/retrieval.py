"""ONI-retrieval (paper §3.2): the LLM's label of a caption, looked up in a hash table.

    r_int(c) = y(c)  if c has been labelled (y in {0, 1}, or a soft label in [0, 1])
    r_int(c) = 0     otherwise

No model is trained; the reward covers exactly the captions the annotator has labelled so far.
A later label for the same caption (a human correction) replaces the earlier one.
"""

from typing import Any

import numpy as np


class RetrievalReward:
    name = "retrieval"

    def __init__(self) -> None:
        self.table: dict[str, float] = {}

    def rewards(self, captions: list[str]) -> np.ndarray:
        return np.array([self.table.get(c, 0.0) for c in captions], dtype=np.float32)

    def add_labels(self, labels: dict[str, float]) -> None:
        self.table.update(labels)

    def wants_annotation(self, caption: str) -> bool:
        return caption not in self.table

    def state_dict(self) -> dict[str, Any]:
        return {"table": dict(self.table)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.table = dict(state["table"])
