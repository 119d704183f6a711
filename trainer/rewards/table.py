"""The part every online method shares: a hash table of the labels seen so far.

Retrieval reads its reward from it; the reward-model methods use it to decide what still needs
annotating and to keep the labels in the checkpoint. The no-op hooks are the defaults of the
``IntrinsicReward`` protocol for methods without a reward model.
"""

from typing import Any


class LabelTable:
    def __init__(self) -> None:
        self.table: dict[str, float] = {}

    def add_labels(self, labels: dict[str, float]) -> None:
        self.table.update(labels)

    def wants_annotation(self, caption: str) -> bool:
        return caption not in self.table

    def add_pairs(self, pairs: list[tuple[str, str, int]]) -> None:
        pass

    def stats(self) -> dict[str, float]:
        return {"oni_labels": float(len(self.table))}

    def appo_update(self) -> None:
        pass

    def close(self) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        return {"table": dict(self.table)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.table = dict(state["table"])
