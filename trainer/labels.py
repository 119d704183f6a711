"""Where labels come from: a source the learner polls without blocking.

The annotator (``trainer.annotator.process.AnnotatorLabelSource``, an LLM behind it) is the real
source; tests and benchmarks use ``ScriptedLabelSource``, which labels captions by a fixed rule so
training can be checked without an LLM.
"""

import re
from typing import Protocol


class LabelSource(Protocol):
    def offer(self, counts: dict[str, int]) -> None:
        """Captions the learner wants labelled, with their occurrences in the batch; must return
        at once."""
        ...

    def poll(self) -> dict[str, float]:
        """Labels that arrived since the last poll (caption -> value); must return at once."""
        ...

    def stats(self) -> dict[str, float]:
        """Counters for the learner's train stats (``oni_...`` keys)."""
        ...

    def close(self) -> None: ...


class ScriptedLabelSource:
    """Labels a caption 1.0 when it matches ``pattern``, else 0.0, as soon as it is offered."""

    def __init__(self, pattern: str = r"\b(gold|kill|welcome)\b") -> None:
        self.pattern = re.compile(pattern, re.IGNORECASE)
        self.pending: dict[str, float] = {}
        self.offered = 0

    def offer(self, counts: dict[str, int]) -> None:
        self.offered += len(counts)
        for caption in counts:
            self.pending[caption] = 1.0 if self.pattern.search(caption) else 0.0

    def poll(self) -> dict[str, float]:
        labels, self.pending = self.pending, {}
        return labels

    def stats(self) -> dict[str, float]:
        return {"oni_scripted_offered": float(self.offered)}

    def close(self) -> None:
        pass
