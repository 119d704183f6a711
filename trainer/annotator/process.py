"""The annotator as its own process beside the learner, and the learner's side of it.

The learner calls ``offer`` and ``poll`` on every batch; both only touch multiprocessing queues
and return at once. The child process runs the asyncio ``Annotator``; it exits when told to, or
when its parent (the learner process) is gone, so a killed trainer leaves nothing behind.
When the run reports to a backend, the child first takes the run's own labels back from SQL
(``SqlReload``: every answer the backend acknowledged, whatever became of the run dir's files),
then brings warm-start labels and human overrides from it (trainer/reporter/follow.py), and
publishes them all like the LLM's labels.
"""

import asyncio
import contextlib
import multiprocessing as mp
import os
import queue
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from oni_core.annotations import LabelRecord, PairLabelRecord
from trainer.annotator.annotator import Annotator, AnnotatorConfig, say
from trainer.annotator.sink import JsonlLabelSink, Record
from trainer.reporter.client import BackendClient, BackendLink
from trainer.reporter.events import append_event
from trainer.reporter.follow import HTTP_TIMEOUT_S, WARM_START_CHUNK, BackendFollower, Failure

STATS_EVERY_S = 1.0


class AnnotatorLabelSource:
    """A ``LabelSource`` backed by an annotator process and an LLM server."""

    def __init__(self, config: AnnotatorConfig, sink_path: Path) -> None:
        ctx = mp.get_context("spawn")
        self.inbox: Any = ctx.Queue(maxsize=10_000)
        self.outbox: Any = ctx.Queue()
        self.offers_dropped = 0
        self.latest: dict[str, float] = {}
        self.pairs: list[tuple[str, str, int]] = []
        self.process = ctx.Process(
            target=run_annotator_process,
            args=(config, str(sink_path), self.inbox, self.outbox, os.getpid()),
            name="oni-annotator",
            daemon=True,
        )
        self.process.start()

    def offer(self, counts: dict[str, int]) -> None:
        try:
            self.inbox.put_nowait(("offer", counts))
        except queue.Full:  # the annotator is far behind; the queue there is bounded anyway
            self.offers_dropped += 1

    def poll(self) -> dict[str, float]:
        labels: dict[str, float] = {}
        while True:
            try:
                kind, payload = self.outbox.get_nowait()
            except queue.Empty:
                return labels
            if kind == "labels":
                labels.update(payload)
            elif kind == "pairs":
                self.pairs.extend(payload)
            else:
                self.latest = payload

    def poll_pairs(self) -> list[tuple[str, str, int]]:
        """The pairs collected by ``poll``, which reads the one pipe both arrive on."""
        pairs, self.pairs = self.pairs, []
        return pairs

    def stats(self) -> dict[str, float]:
        alive = float(self.process.is_alive())
        counters = {**self.latest, "offers_dropped": self.offers_dropped, "alive": alive}
        return {f"oni_annotator_{k}": float(v) for k, v in counters.items()}

    def close(self) -> None:
        with contextlib.suppress(queue.Full):
            self.inbox.put_nowait(("stop", None))
        self.process.join(timeout=10)
        if self.process.is_alive():
            self.process.kill()


def run_annotator_process(
    config: AnnotatorConfig, sink_path: str, inbox: Any, outbox: Any, parent_pid: int
) -> None:
    asyncio.run(_serve(config, Path(sink_path), inbox, outbox, parent_pid))


async def _serve(
    config: AnnotatorConfig, sink_path: Path, inbox: Any, outbox: Any, parent_pid: int
) -> None:
    annotator = Annotator(config, JsonlLabelSink(sink_path), lambda r: outbox.put(_message(r)))
    annotator.resume()
    reload = SqlReload(config.backend, annotator) if config.backend else None
    reloading = asyncio.create_task(reload.run()) if reload else None
    follower = BackendFollower(config.backend, annotator) if config.backend else None
    # With warm start, the LLM is asked nothing until the first attempt is over (the labels of
    # earlier runs are the point); if that attempt fails, the follower retries in the background.
    warm = (
        asyncio.create_task(follower.warm_start())
        if follower and follower.link.warm_start
        else None
    )
    following: asyncio.Task | None = None
    task: asyncio.Task | None = None
    breaker = BreakerEvents(annotator, sink_path.parent)
    loop = asyncio.get_running_loop()
    next_stats = loop.time()
    while task is None or not task.done():
        if _drain(inbox, annotator) or os.getppid() != parent_pid:
            annotator.stop()
            break
        if task is None and all(t is None or t.done() for t in (reloading, warm)):
            task = asyncio.create_task(annotator.run())
            if follower is not None:
                following = asyncio.create_task(follower.run())
        if loop.time() >= next_stats:
            outbox.put(("stats", _stats(annotator, reload)))
            breaker.check()
            next_stats = loop.time() + STATS_EVERY_S
        await asyncio.sleep(0.02)
    if follower is not None:
        follower.stopping.set()
        for pending in (reloading, warm, following):
            if pending is not None:
                pending.cancel()
                await asyncio.gather(pending, return_exceptions=True)
    if task is not None:
        await task
    stats = _stats(annotator, reload)
    outbox.put(("stats", stats))
    say(
        f"stopped: {stats['labelled']} labelled, {stats['parse_failures']} parse failures, "
        f"{stats['failed_batches']} failed batches, {stats['queue_size']} captions left queued"
    )


class SqlReload:
    """The run's own labels from SQL (``GET /api/runs/{id}/labels/own``), adopted before the LLM
    is asked anything: a caption the backend acknowledged is never asked about again.

    One attempt: with the backend down the run goes on with its ``labels.jsonl`` (which holds
    every answer SQL has, unless it was lost). ``count`` is what SQL brought back, also the labels
    the file already had; it is reported apart from the warm start's labels of earlier runs.
    """

    def __init__(self, link: BackendLink, annotator: Annotator) -> None:
        self.link = link
        self.annotator = annotator
        self.count = 0

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        client = BackendClient(self.link, timeout_s=HTTP_TIMEOUT_S)
        try:
            await asyncio.to_thread(self._stream, client, loop)
        except Failure as error:
            say(f"own labels from SQL: backend {self.link.url} did not answer ({error})")
            return
        finally:
            client.close()
        say(f"own labels from SQL: {self.count} labels of this run from {self.link.url}")

    def _stream(self, client: BackendClient, loop: asyncio.AbstractEventLoop) -> None:
        chunk: dict[str, float] = {}
        for caption, value in client.own_labels():
            chunk[caption] = value
            if len(chunk) >= WARM_START_CHUNK:
                loop.call_soon_threadsafe(self._adopt, chunk)
                chunk = {}
        if chunk:
            loop.call_soon_threadsafe(self._adopt, chunk)

    def _adopt(self, labels: dict[str, float]) -> None:
        self.annotator.adopt(labels, "own")
        self.count += len(labels)


def _stats(annotator: Annotator, reload: SqlReload | None) -> dict[str, float]:
    return {**annotator.snapshot(), "sql_reloaded": reload.count if reload else 0}


class BreakerEvents:
    """Run events when the LLM client's circuit breaker opens and when it closes again."""

    def __init__(self, annotator: Annotator, run_dir: Path) -> None:
        self.annotator = annotator
        self.run_dir = run_dir
        self.open = False

    def check(self) -> None:
        breaker = self.annotator.llm.breaker
        now_open = breaker.state != "closed"
        if now_open == self.open:
            return
        self.open = now_open
        if now_open:
            append_event(
                self.run_dir, "annotator_breaker_opened",
                f"the LLM server at {self.annotator.config.url} stopped answering",
                times_opened=breaker.times_opened,
            )  # fmt: skip
        else:
            append_event(
                self.run_dir, "annotator_breaker_closed",
                f"the LLM server at {self.annotator.config.url} answers again",
            )  # fmt: skip


def _drain(inbox: Any, annotator: Annotator) -> bool:
    """Hand every waiting offer to the annotator; True when told to stop."""
    while True:
        try:
            kind, payload = inbox.get_nowait()
        except queue.Empty:
            return False
        if kind == "stop":
            return True
        annotator.offer(payload)


def _message(records: Sequence[Record]) -> tuple[str, Any]:
    # One annotator labels either single captions or pairs, never both (AnnotatorConfig.annotate):
    # the isinstance filters drop nothing.
    if records[0].kind == "pair":
        pairs = [r for r in records if isinstance(r, PairLabelRecord)]
        return "pairs", [(r.caption_a, r.caption_b, r.preference) for r in pairs]
    return "labels", {r.caption: r.value for r in records if isinstance(r, LabelRecord)}
