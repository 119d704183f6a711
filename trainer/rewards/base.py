"""What every intrinsic reward method provides to the learner."""

from typing import Any, Protocol

import numpy as np


class IntrinsicReward(Protocol):
    name: str

    def rewards(self, captions: list[str], occurrences: np.ndarray | None = None) -> np.ndarray:
        """r_int(c) for each caption (float32); called once per unique caption of a batch, with
        how often each occurs in it (None: once), for statistics "over the experience"."""
        ...

    def add_labels(self, labels: dict[str, float]) -> None:
        """New LLM (or human) labels: caption -> value in [0, 1]."""
        ...

    def wants_annotation(self, caption: str) -> bool:
        """Whether this caption should be offered to the annotator."""
        ...

    def add_pairs(self, pairs: list[tuple[str, str, int]]) -> None:
        """New preference labels (caption_a, caption_b, 0 tie / 1 a / 2 b); ranking uses them."""
        ...

    def stats(self) -> dict[str, float]:
        """Method-specific scalars for the learner's train stats (``oni_...`` keys)."""
        ...

    def appo_update(self) -> None:
        """The learner has made one APPO update (the clock a reward model trains by)."""
        ...

    def close(self) -> None:
        """Stop background work (a feedback thread)."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...
