"""Where labels come from: a source the learner polls without blocking.

The annotator (LLM client) is one source; tests and benchmarks use ``ScriptedLabelSource``, which
labels captions by a fixed rule so training can be checked without an LLM.
"""

import re
from typing import Protocol


class LabelSource(Protocol):
    def offer(self, captions: list[str]) -> None:
        """Captions the learner wants labelled; must return at once."""
        ...

    def poll(self) -> dict[str, float]:
        """Labels that arrived since the last poll (caption -> value); must return at once."""
        ...

    def close(self) -> None: ...


class ScriptedLabelSource:
    """Labels a caption 1.0 when it matches ``pattern``, else 0.0, as soon as it is offered."""

    def __init__(self, pattern: str = r"\b(gold|kill|welcome)\b") -> None:
        self.pattern = re.compile(pattern, re.IGNORECASE)
        self.pending: dict[str, float] = {}
        self.offered = 0

    def offer(self, captions: list[str]) -> None:
        self.offered += len(captions)
        for caption in captions:
            self.pending[caption] = 1.0 if self.pattern.search(caption) else 0.0

    def poll(self) -> dict[str, float]:
        labels, self.pending = self.pending, {}
        return labels

    def close(self) -> None:
        pass
