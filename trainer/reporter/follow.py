"""The annotator's side of the backend: warm-start labels before it asks the LLM, then human label
overrides, polled. Both fail soft: with the backend down, training goes on and they retry.

The HTTP calls are blocking (one small client for the whole trainer) and run in a worker thread;
what they bring back is handed to the annotator on its own event loop, a chunk at a time, so a
large warm start never sits in memory twice.
"""

import asyncio
import threading
from collections.abc import Callable

from trainer.annotator.annotator import Annotator, say
from trainer.reporter.client import (
    BackendClient,
    BackendLink,
    BackendUnavailable,
    BatchRejected,
    ReportingRefused,
)

OVERRIDES_EVERY_S = 5.0
OVERRIDES_PAGE = 1_000
WARM_START_CHUNK = 5_000
HTTP_TIMEOUT_S = 10.0  # bounds how long a stopping annotator waits for a request in flight
Failure = (BackendUnavailable, BatchRejected, ReportingRefused)


class BackendFollower:
    def __init__(self, link: BackendLink, annotator: Annotator) -> None:
        self.link = link
        self.annotator = annotator
        self.client = BackendClient(link, timeout_s=HTTP_TIMEOUT_S)
        self.after = 0  # the newest override id adopted
        self.warm_started = not link.warm_start
        self.stopping = threading.Event()
        self._failing = False

    async def warm_start(self) -> bool:
        """Adopt every warm-start label of the run; False when the backend did not answer."""
        loop = asyncio.get_running_loop()

        def hand_over(chunk: dict[str, float]) -> None:
            loop.call_soon_threadsafe(self.annotator.adopt, chunk, "warm_start")

        try:
            count = await asyncio.to_thread(self._stream_warm_start, hand_over)
        except Failure as error:
            self._failed("warm start", error)
            return False
        if not self.stopping.is_set():
            self.warm_started = True
            say(f"warm start: {count} labels of earlier runs from {self.link.url}")
        return self.warm_started

    def _stream_warm_start(self, hand_over: Callable[[dict[str, float]], None]) -> int:
        chunk: dict[str, float] = {}
        count = 0
        for caption, value in self.client.warm_start():
            if self.stopping.is_set():
                break
            chunk[caption] = value
            count += 1
            if len(chunk) >= WARM_START_CHUNK:
                hand_over(chunk)
                chunk = {}
        if chunk:
            hand_over(chunk)
        return count

    async def poll_overrides(self) -> None:
        try:
            while not self.stopping.is_set():
                page = await asyncio.to_thread(self.client.overrides, self.after, OVERRIDES_PAGE)
                if page:
                    # Oldest first: a caption overridden twice keeps its newest value.
                    self.annotator.adopt({o["caption"]: o["value"] for o in page}, "override")
                    self.after = page[-1]["id"]
                if len(page) < OVERRIDES_PAGE:
                    break
        except Failure as error:
            self._failed("label overrides", error)
            return
        if self._failing:
            say(f"backend {self.link.url} reachable again")
            self._failing = False

    async def run(self) -> None:
        """Warm start (retried until it has succeeded once), then overrides, every few seconds."""
        try:
            while not self.stopping.is_set():
                if not self.warm_started:
                    await self.warm_start()
                await self.poll_overrides()
                await asyncio.sleep(OVERRIDES_EVERY_S)
        finally:
            self.client.close()

    def _failed(self, what: str, error: Exception) -> None:
        if not self._failing:  # one line per outage, not one per retry
            say(f"{what}: backend {self.link.url} did not answer ({error}); training goes on")
            self._failing = True
