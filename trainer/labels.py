"""Where labels come from: a source the learner polls without blocking.

The annotator (``trainer.annotator.process.AnnotatorLabelSource``, an LLM behind it) is the real
source; tests and benchmarks use ``ScriptedLabelSource``, which labels by a fixed rule so
training can be checked without an LLM.
"""

import re
from typing import Literal, Protocol

from trainer.annotator.pairs import PairSampler
from trainer.behaviours import GOLD_PICKUP, KILL, LEVEL_UP

# The scripted source's helpful captions: the hero's own kills, gold pickups and level-ups, what
# the episode statistics measure. The earlier rule, ``gold|kill|welcome`` anywhere, paid the
# pet's gold ("The kitten picks up a gold piece.": 35% of its positives by occurrence in the
# caption corpus, against 13% for the hero's own pickups) and every episode's first caption
# ("Hello Agent, welcome to NetHack!").
SCRIPTED_HELPFUL = f"{KILL}|{GOLD_PICKUP}|{LEVEL_UP}"

Feedback = Literal["labels", "pairs"]
Pair = tuple[str, str, int]  # caption_a, caption_b, preference (0 tie, 1 a, 2 b)


class LabelSource(Protocol):
    def offer(self, counts: dict[str, int]) -> None:
        """Captions the learner wants labelled, with their occurrences in the batch; must return
        at once."""
        ...

    def poll(self) -> dict[str, float]:
        """Labels that arrived since the last poll (caption -> value); must return at once."""
        ...

    def poll_pairs(self) -> list[Pair]:
        """Preference labels that arrived since the last poll; must return at once."""
        ...

    def stats(self) -> dict[str, float]:
        """Counters for the learner's train stats (``oni_...`` keys)."""
        ...

    def close(self) -> None: ...


class ScriptedLabelSource:
    """Labels a caption 1.0 when it matches ``pattern`` (default :data:`SCRIPTED_HELPFUL`), else
    0.0, as soon as it is offered.

    For ``pairs`` feedback it draws pairs the way the annotator does (natural frequency) and
    prefers the caption that matches; both or neither matching is a tie.
    """

    def __init__(
        self,
        feedback: Feedback = "labels",
        pattern: str = SCRIPTED_HELPFUL,
        pairs_per_offer: int = 10,
    ) -> None:
        self.feedback = feedback
        self.pattern = re.compile(pattern)
        self.pairs_per_offer = pairs_per_offer
        self.sampler = PairSampler(per_offer=pairs_per_offer, max_credit=pairs_per_offer)
        self.pending: dict[str, float] = {}
        self.pending_pairs: list[Pair] = []
        self.offered = 0

    def label(self, caption: str) -> float:
        return 1.0 if self.pattern.search(caption) else 0.0

    def offer(self, counts: dict[str, int]) -> None:
        self.offered += len(counts)
        if self.feedback == "labels":
            self.pending.update({c: self.label(c) for c in counts})
            return
        self.sampler.add(counts)
        for a, b in self.sampler.sample(self.pairs_per_offer):
            la, lb = self.label(a), self.label(b)
            self.pending_pairs.append((a, b, 0 if la == lb else (1 if la > lb else 2)))

    def poll(self) -> dict[str, float]:
        labels, self.pending = self.pending, {}
        return labels

    def poll_pairs(self) -> list[Pair]:
        pairs, self.pending_pairs = self.pending_pairs, []
        return pairs

    def stats(self) -> dict[str, float]:
        return {"oni_scripted_offered": float(self.offered)}

    def close(self) -> None:
        pass
