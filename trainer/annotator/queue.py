"""Which captions the annotator sends next: a bounded queue that never sends a caption twice.

A caption is in exactly one place: queued, in flight, or answered. Offers of a caption that is
in flight or answered are ignored, so however often the learner offers it, the LLM sees it once.
When the queue is full the caption offered longest ago is dropped (and counted); a dropped
caption may be offered again later.
"""

import heapq
from collections import OrderedDict
from dataclasses import dataclass
from typing import Literal

Order = Literal["lifo", "frequency"]
ORDERS: tuple[Order, ...] = ("lifo", "frequency")


@dataclass
class QueueStats:
    offered: int = 0  # new captions accepted into the queue
    dropped: int = 0  # pushed out by newer offers when full
    ignored: int = 0  # offers of captions already queued, in flight or answered
    requeued: int = 0  # returned after a failed request


class AnnotationQueue:
    """``lifo`` (the paper's default) sends the most recently offered first; ``frequency`` sends
    the captions the agent has seen most often while they waited."""

    def __init__(self, max_size: int = 10_000, order: Order = "lifo") -> None:
        if order not in ORDERS:
            raise ValueError(f"order must be one of {ORDERS}, not {order!r}")
        if max_size < 1:
            raise ValueError("max_size must be at least 1")
        self.max_size = max_size
        self.order = order
        # Insertion order is offer recency: oldest first, so dropping pops from the front.
        self.queued: OrderedDict[str, int] = OrderedDict()
        self.in_flight: set[str] = set()
        self.answered: set[str] = set()
        self.stats = QueueStats()

    def __len__(self) -> int:
        return len(self.queued)

    def offer(self, counts: dict[str, int]) -> None:
        """Captions the learner saw unlabelled, with how often they occurred in its batch."""
        for caption, count in counts.items():
            if caption in self.queued:
                self.queued[caption] += count
                self.queued.move_to_end(caption)
                self.stats.ignored += 1
            elif caption in self.in_flight or caption in self.answered:
                self.stats.ignored += 1
            else:
                self.queued[caption] = count
                self.stats.offered += 1
                if len(self.queued) > self.max_size:
                    self.queued.popitem(last=False)
                    self.stats.dropped += 1

    def take(self, n: int) -> list[str]:
        """Up to ``n`` captions to send now; they are in flight until ``finish`` or ``requeue``."""
        n = min(n, len(self.queued))
        if self.order == "lifo":
            batch = [self.queued.popitem(last=True)[0] for _ in range(n)]
        else:
            batch = heapq.nlargest(n, self.queued, key=self.queued.__getitem__)
            for caption in batch:
                del self.queued[caption]
        self.in_flight.update(batch)
        return batch

    def finish(self, captions: list[str]) -> None:
        """The LLM answered these (a label or a parse failure): never send them again."""
        self.in_flight.difference_update(captions)
        self.answered.update(captions)

    def requeue(self, captions: list[str]) -> None:
        """The request failed before an answer: send these again, ahead of older offers."""
        for caption in captions:
            if caption in self.in_flight:
                self.in_flight.discard(caption)
                self.queued[caption] = self.queued.get(caption, 0) + 1
                self.stats.requeued += 1
        while len(self.queued) > self.max_size:
            self.queued.popitem(last=False)
            self.stats.dropped += 1

    def mark_answered(self, captions: list[str]) -> None:
        """Captions answered in an earlier session of the run (read back from the sink)."""
        for caption in captions:
            self.queued.pop(caption, None)
        self.answered.update(captions)
