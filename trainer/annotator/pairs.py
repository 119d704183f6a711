"""Caption pairs for preference labels (ONI-ranking, Motif).

The paper found that deduplicating the caption list breaks ONI-ranking: pairs must be drawn with
the agent's natural caption frequencies. ``PairSampler`` keeps a uniform sample of caption
*occurrences* (reservoir sampling, so a bounded list still follows the frequencies) and draws
both captions of a pair uniformly from it.
"""

import random


class PairSampler:
    def __init__(self, capacity: int = 10_000, seed: int = 0) -> None:
        self.capacity = capacity
        self.occurrences: list[str] = []
        self.seen = 0
        self.rng = random.Random(seed)
        self.sampled: set[tuple[str, str]] = set()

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

    def sample(self, n: int, max_tries: int = 10) -> list[tuple[str, str]]:
        """Up to ``n`` pairs not sampled before (as an unordered pair); identical pairs allowed."""
        pairs: list[tuple[str, str]] = []
        if not self.occurrences:
            return pairs
        for _ in range(n * max_tries):
            if len(pairs) == n:
                break
            a, b = self.rng.choice(self.occurrences), self.rng.choice(self.occurrences)
            key = (a, b) if a <= b else (b, a)
            if key not in self.sampled:
                self.sampled.add(key)
                pairs.append((a, b))
        return pairs
