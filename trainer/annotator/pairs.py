"""Caption pairs for preference labels (ONI-ranking, Motif).

The paper's ranking ablation: pairs must be drawn from the list of every caption *occurrence*
(c1, c2 ~ Uniform(L x L), with replacement), so that frequent captions, the blank message above
all, keep their natural share of the training pairs; the deduplicated list fails to learn.
``PairSampler`` keeps a uniform sample of occurrences (reservoir sampling, so a bounded list still
follows the frequencies) and draws both captions of a pair from it, with replacement: a pair may
come again, and then it enters the training list again. ``answers`` holds what the LLM said about
each unordered pair, so that a pair drawn again is never sent twice (``known``).

Draws are paced by the learner, as in the authors' code (10 pairs per learner batch, none while
the LLM's backlog holds 2 x its batch): each ``add`` (one learner batch) grants ``per_offer``
draws, and at most ``max_credit`` wait. Without the pacing, a pair answered from ``answers`` costs
nothing, and the sampler would fill the training list as fast as the CPU draws.
"""

import random

from oni_core.annotations import Preference

Key = tuple[str, str]
# Preference codes (trainer.labels.Pair): 0 tie, 1 the first caption, 2 the second.
SWAPPED: dict[Preference, Preference] = {0: 0, 1: 2, 2: 1}


def pair_key(a: str, b: str) -> Key:
    """The unordered pair, as stored in ``answers``."""
    return (a, b) if a <= b else (b, a)


class PairSampler:
    def __init__(
        self,
        capacity: int = 10_000,
        seed: int = 0,
        per_offer: int = 10,
        max_credit: int | None = None,
    ) -> None:
        """max_credit: draws that may wait, by default 20 batches' worth (the authors' 200)."""
        if per_offer < 1:
            raise ValueError(f"pairs per batch must be at least 1, not {per_offer}")
        self.capacity = capacity
        self.per_offer = per_offer
        self.max_credit = 20 * per_offer if max_credit is None else max_credit
        self.occurrences: list[str] = []
        self.seen = 0
        self.credit = 0
        self.rng = random.Random(seed)
        # Each preference oriented as pair_key orders the captions.
        self.answers: dict[Key, Preference] = {}

    def add(self, counts: dict[str, int]) -> None:
        for caption, count in counts.items():
            for _ in range(count):
                self.seen += 1
                if len(self.occurrences) < self.capacity:
                    self.occurrences.append(caption)
                else:
                    slot = self.rng.randrange(self.seen)
                    if slot < self.capacity:
                        self.occurrences[slot] = caption
        self.credit = min(self.credit + self.per_offer, self.max_credit)

    def sample(self, n: int) -> list[tuple[str, str]]:
        """Up to ``n`` pairs (as many as the credit allows), uniform over occurrence pairs with
        replacement: identical and earlier pairs included."""
        if not self.occurrences:
            return []
        drawn = min(n, self.credit)
        self.credit -= drawn
        choice = self.rng.choice
        return [(choice(self.occurrences), choice(self.occurrences)) for _ in range(drawn)]

    def remember(self, a: str, b: str, preference: Preference) -> None:
        key = pair_key(a, b)
        self.answers[key] = preference if key == (a, b) else SWAPPED[preference]

    def known(self, a: str, b: str) -> Preference | None:
        """The stored preference for (a, b) in this order, or None if never answered."""
        key = pair_key(a, b)
        stored = self.answers.get(key)
        if stored is None or key == (a, b):
            return stored
        return SWAPPED[stored]
