"""The annotator: captions in, labels out, never blocking the learner (paper §3.1 "LLM worker").

``offer`` only touches in-memory structures. ``run`` keeps ``concurrency`` requests in flight:
each dispatcher takes a batch from the queue, asks the LLM, parses strictly (one follow-up
question for an answer that does not parse), writes every answer to the sink, then publishes the
labels. A batch the server did not answer goes back to the queue; the circuit breaker in the
client keeps the dispatchers idle while the server is down.

Labels from SQL (``adopt``: warm start from earlier runs, human overrides) are published like
the LLM's and their captions are never asked about; an override also wins over an LLM answer
that was already on its way.
"""

import asyncio
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from typing import Any, Literal

from oni_core.annotations import LabelRecord, PairLabelRecord, Preference
from trainer.annotator.client import LLMClient, RequestRejected, ServerUnavailable
from trainer.annotator.pairs import PairSampler, pair_key
from trainer.annotator.parsing import (
    LABEL_FOLLOW_UP,
    PAIR_FOLLOW_UP,
    TIE,
    parse_label,
    parse_preference,
    soft_label,
)
from trainer.annotator.prompts import ChatFormat, Message, PromptSpec, chat_format_for
from trainer.annotator.queue import AnnotationQueue, Order
from trainer.annotator.sink import LabelSink, Record
from trainer.reporter.client import BackendLink

Mode = Literal["generate", "score"]
Endpoint = Literal["completions", "chat"]
VLLM_BATCH_SIZE = 100  # prompts per /v1/completions request (paper appendix, table 4)
FOLLOW_UP_MARK = "\n\n[follow-up]\n"


@dataclass(frozen=True)
class AnnotatorConfig:
    url: str
    model: str
    goal: str = "default"
    mode: Mode = "generate"  # the paper's: reasoning, then <label>; "score": P(FOO) in one pass
    endpoint: Endpoint = "completions"  # generate mode only; score always uses completions
    annotate: Literal["labels", "pairs"] = "labels"
    batch_size: int | None = None  # None: 100 for vLLM, 1 for servers that take one prompt
    concurrency: int = 2  # requests in flight
    pairs_per_batch: int = 10  # pairs drawn per learner batch (pairs.PairSampler's per_offer)
    order: Order = "lifo"
    queue_size: int = 10_000
    temperature: float = 0.1
    max_tokens: int = 4096
    top_logprobs: int = 20
    timeout_s: float = 120.0
    retries: int = 2
    chat_format: str = "auto"
    run_id: int | None = None
    prompt: PromptSpec | None = None  # the run's pinned version; None: the shipped one for goal
    backend: BackendLink | None = None  # where warm-start labels and overrides come from
    # The LLM server's API key (vLLM --api-key, a hosted endpoint): out of every repr and log.
    api_key: str | None = field(default=None, repr=False)


@dataclass
class AnnotatorStats:
    sent: int = 0  # captions (or pairs) sent to the LLM
    duplicate_sends: int = 0  # captions sent again after their answer was recorded: must stay 0
    labelled: int = 0
    parse_failures: int = 0
    rejected: int = 0
    follow_ups: int = 0
    failed_batches: int = 0  # requeued because the server gave no answer
    free_ties: int = 0  # identical pairs, recorded as ties without an LLM call
    reused_pairs: int = 0  # pairs drawn again, trained on again with their stored answer
    internal_errors: int = 0  # exceptions in the annotator's own code (reported, then skipped)
    warm_start_labels: int = 0  # labels of earlier runs taken from SQL before asking the LLM
    overrides: int = 0  # human labels received from the backend


@dataclass
class _Answer:
    value: Any  # parsed value, None when the answer did not parse
    raw: str
    llm_calls: int
    latency_s: float


@dataclass
class Annotator:
    config: AnnotatorConfig
    sink: LabelSink
    publish: Callable[[Sequence[Record]], None]  # the records that carry a label
    client: LLMClient | None = None
    stats: AnnotatorStats = field(default_factory=AnnotatorStats)

    def __post_init__(self) -> None:
        kind = "pair" if self.config.annotate == "pairs" else "label"
        self.prompt = self.config.prompt or PromptSpec.shipped(self.config.goal, kind)
        if self.prompt.kind != kind:
            raise ValueError(f"annotate={self.config.annotate} needs a {kind} prompt")
        if self.config.mode == "score" and kind == "pair":
            raise ValueError("score mode labels single captions; pairs need generate mode")
        self.client = self.client or LLMClient(
            self.config.url, self.config.model, self.config.timeout_s, self.config.retries,
            api_key=self.config.api_key,
        )  # fmt: skip
        self.format = chat_format_for(self.config.model, self.config.chat_format)
        self.queue = AnnotationQueue(self.config.queue_size, self.config.order)
        self.pairs = PairSampler(per_offer=self.config.pairs_per_batch)
        self._waiting: dict[tuple[str, str], list[tuple[str, str]]] = {}  # asked: later draws
        self.batch_size = self.config.batch_size or 1
        self.answered: set[str] = set()  # checked independently of the queue's own bookkeeping
        self.overridden: set[str] = set()  # captions a human labelled: the LLM's answer is unused
        self.connected = False
        self._work = asyncio.Event()
        self._stopping = asyncio.Event()

    @property
    def llm(self) -> LLMClient:
        """``client``, never None once ``__post_init__`` has made one for the config's server."""
        assert self.client is not None
        return self.client

    # --- called by the owner (learner side) -------------------------------------------------

    def resume(self) -> None:
        """Take back the answers of earlier sessions of this run from the sink. Pair answers only
        stop pairs from being asked again: the reward model's training list is in its checkpoint."""
        if self.config.annotate == "pairs":
            previous_pairs = self.sink.previous_pairs(self.prompt.sha256, self.config.model)
            for (a, b), preference in previous_pairs.items():
                self.pairs.remember(a, b, preference)
            return
        previous = self.sink.previous_labels(self.prompt.sha256, self.config.model)
        self.queue.mark_answered(list(previous))
        self.answered.update(previous)
        self._publish_values({c: v for c, v in previous.items() if v is not None})

    def adopt(
        self, labels: dict[str, float], source: Literal["warm_start", "own", "override"]
    ) -> None:
        """Labels from SQL: earlier runs' LLM answers (``warm_start``), this run's own answers
        acknowledged by the backend (``own``, after a restart; answers already on file stay), or
        human ``override``s (they replace any label)."""
        if self.config.annotate != "labels":
            return
        if source == "override":
            self.overridden.update(labels)
            self.stats.overrides += len(labels)
        else:
            labels = {c: v for c, v in labels.items() if c not in self.answered}
            if source == "warm_start":
                self.stats.warm_start_labels += len(labels)
        captions = list(labels)
        self.queue.mark_answered(captions)
        # Not asked again even if a request about it is in flight: its answer is recorded, and
        # requeue() would otherwise put it back.
        self.queue.in_flight.difference_update(captions)
        self.answered.update(captions)
        self._publish_values(labels)

    def _publish_values(self, labels: dict[str, float]) -> None:
        """Labels that are not new LLM answers: published, never written to the sink again."""
        records = [
            LabelRecord(caption=c, value=v, raw="", latency_s=0, llm_calls=0, **self._common("ok"))
            for c, v in labels.items()
        ]
        if records:
            self.publish(records)

    def offer(self, counts: dict[str, int]) -> None:
        if self.config.annotate == "pairs":
            self.pairs.add(counts)
        else:
            self.queue.offer(counts)
        self._work.set()

    def stop(self) -> None:
        self._stopping.set()

    def snapshot(self) -> dict[str, float]:
        """Counters for the learner's train stats."""
        return {
            **asdict(self.stats),
            **{f"queue_{k}": v for k, v in asdict(self.queue.stats).items()},
            "queue_size": len(self.queue),
            "in_flight": len(self.queue.in_flight),
            "server_requests": self.llm.stats.requests,
            "server_failed_attempts": self.llm.stats.failed_attempts,
            "breaker_open": float(self.llm.breaker.state != "closed"),
            "breaker_times_opened": self.llm.breaker.times_opened,
        }

    async def run(self) -> None:
        await self._connect()
        dispatchers = [
            asyncio.create_task(self._dispatch_loop()) for _ in range(self.config.concurrency)
        ]
        await self._stopping.wait()
        for task in dispatchers:
            task.cancel()
        await asyncio.gather(*dispatchers, return_exceptions=True)
        await self.llm.aclose()

    # --- the loop ---------------------------------------------------------------------------

    async def _connect(self) -> None:
        waiting_said = False
        while not self._stopping.is_set():
            try:
                models = await self.llm.models()
                break
            except ServerUnavailable as error:
                if not waiting_said:
                    say(f"waiting for the LLM server at {self.config.url} ({error})")
                    waiting_said = True
                await self._pause(max(self.llm.breaker.wait_s(), 1.0))
        else:
            return
        served = [m.get("id") for m in models]
        if self.config.model not in served:
            say(f"warning: {self.config.url} serves {served}, not {self.config.model!r}")
        if self.config.batch_size is None:
            vllm = any(m.get("owned_by") == "vllm" for m in models)
            self.batch_size = VLLM_BATCH_SIZE if vllm else 1
        self.connected = True
        say(
            f"connected to {self.config.url}: model {self.config.model}, mode {self.config.mode},"
            f" {self.batch_size} per request, {self.config.concurrency} in flight"
        )

    async def _dispatch_loop(self) -> None:
        step = self._pair_step if self.config.annotate == "pairs" else self._label_step
        while not self._stopping.is_set():
            wait = self.llm.breaker.wait_s()
            if wait > 0:
                await self._pause(wait)
                continue
            try:
                busy = await step()
            except Exception as error:  # a bug must not silently stop annotation for good
                self.stats.internal_errors += 1
                say(f"error: {type(error).__name__}: {error}")
                busy = False
            if not busy:
                self._work.clear()
                await self._pause(0.5, self._work)

    async def _label_step(self) -> bool:
        batch = self.queue.take(self.batch_size)
        if not batch:
            return False
        self.stats.sent += len(batch)
        self.stats.duplicate_sends += sum(c in self.answered for c in batch)
        try:
            if self.config.mode == "score":
                records = await self._score(batch)
            else:
                conversations = [self.prompt.messages(caption=c) for c in batch]
                answers = await self._ask_parsed(conversations, parse_label, LABEL_FOLLOW_UP)
                records = [
                    self._label_record(c, a) for c, a in zip(batch, answers, strict=True) if a
                ]
        except ServerUnavailable:
            self.queue.requeue(batch)
            self.stats.failed_batches += 1
            return True
        except RequestRejected as error:
            records = [
                LabelRecord(
                    caption=c,
                    raw=str(error),
                    latency_s=0,
                    llm_calls=1,
                    **self._common("rejected", "the server refused the request"),
                )  # fmt: skip
                for c in batch
            ]
        answered = {r.caption for r in records}
        self.queue.requeue([c for c in batch if c not in answered])
        self.queue.finish(list(answered))
        self.answered.update(answered)
        self._emit(records)
        return True

    async def _pair_step(self) -> bool:
        """Draws pairs; asks the LLM only about pairs never answered (trainer/annotator/pairs.py).

        A pair drawn again enters the training list again with its stored answer: published, not
        written to the sink, which keeps one record per LLM answer. So does a pair drawn while an
        answer about it is on its way (``_waiting``)."""
        drawn = self.pairs.sample(self.batch_size)
        if not drawn:
            return False
        records: list[PairLabelRecord] = []
        reused: list[PairLabelRecord] = []
        asked: list[tuple[str, str]] = []
        for a, b in drawn:
            key = pair_key(a, b)
            known = self.pairs.known(a, b)
            if known is not None:
                reused.append(self._stored_pair(a, b, known))
            elif a == b:  # an identical pair is a tie: no LLM call (as Motif's annotator)
                self.pairs.remember(a, b, TIE)
                records.append(self._stored_pair(a, b, TIE))
                self.stats.free_ties += 1
            elif key in self._waiting:
                self._waiting[key].append((a, b))
            else:
                self._waiting[key] = []
                asked.append((a, b))
        if asked:
            try:
                records += await self._ask_pairs(asked, reused)
            finally:  # whatever happened, nothing is on its way any more
                for a, b in asked:
                    self._waiting.pop(pair_key(a, b), None)
        self._emit(records)  # the answers on record before any copy of them is trained on
        self.stats.reused_pairs += len(reused)
        if reused:
            self.publish(reused)
        return True

    async def _ask_pairs(
        self, asked: list[tuple[str, str]], reused: list[PairLabelRecord]
    ) -> list[PairLabelRecord]:
        """The LLM's records for ``asked``; copies for the draws that waited on them go to
        ``reused``. A pair the server gave no answer about stays unanswered, to be drawn again."""
        self.stats.sent += len(asked)
        conversations = [self.prompt.messages(caption_1=a, caption_2=b) for a, b in asked]
        try:
            answers = await self._ask_parsed(conversations, parse_preference, PAIR_FOLLOW_UP)
        except ServerUnavailable:
            answers = [None] * len(asked)
            self.stats.failed_batches += 1
        records = []
        for (a, b), answer in zip(asked, answers, strict=True):
            if answer is None:
                continue
            records.append(
                self._pair_record(
                    a,
                    b,
                    answer.value,
                    raw=answer.raw,
                    latency_s=answer.latency_s,
                    llm_calls=answer.llm_calls,
                )  # fmt: skip
            )
            if answer.value is not None:
                self.pairs.remember(a, b, answer.value)
                reused += [
                    self._stored_pair(c1, c2, self.pairs.known(c1, c2))
                    for c1, c2 in self._waiting.get(pair_key(a, b), [])
                ]
        return records

    def _stored_pair(self, a: str, b: str, preference: Preference | None) -> PairLabelRecord:
        """A record of an answer that cost no LLM call (a free tie, or an answer given before)."""
        return self._pair_record(a, b, preference, raw="", latency_s=0, llm_calls=0)

    def _pair_record(
        self, a: str, b: str, preference: Preference | None, **answer: Any
    ) -> PairLabelRecord:
        status = "ok" if preference is not None else "parse_failure"
        return PairLabelRecord(
            caption_a=a,
            caption_b=b,
            preference=preference,
            **answer,
            **self._common(status, None if preference is not None else "no best_description"),
        )

    # --- talking to the LLM -----------------------------------------------------------------

    async def _ask(self, conversations: list[list[Message]]) -> list[str]:
        params = generate_params(self.config)
        if self.config.endpoint == "chat":
            replies = [self.llm.chat(c, **params) for c in conversations]
            return list(await asyncio.gather(*replies))
        prompts = [self.format.prompt(c) for c in conversations]
        return [choice["text"] for choice in await self.llm.complete(prompts, **params)]

    async def _ask_parsed(
        self, conversations: list[list[Message]], parse: Callable[[str], Any], follow_up: str
    ) -> list[_Answer | None]:
        """Parsed answers; an unparsed one gets one follow-up question in the same conversation.

        An entry is None when the follow-up itself got no answer from the server.
        """
        start = time.monotonic()
        texts = await self._ask(conversations)
        latency = time.monotonic() - start
        answers: list[_Answer | None] = [_Answer(parse(t), t, 1, latency) for t in texts]
        retry = [i for i, a in enumerate(answers) if a is not None and a.value is None]
        if not retry:
            return answers
        self.stats.follow_ups += len(retry)
        again = [
            [
                *conversations[i],
                {"role": "assistant", "content": texts[i]},
                {"role": "user", "content": follow_up},
            ]
            for i in retry
        ]
        start = time.monotonic()
        try:
            second = await self._ask(again)
        except ServerUnavailable:
            for i in retry:
                answers[i] = None
            return answers
        extra = time.monotonic() - start
        for i, text in zip(retry, second, strict=True):
            answers[i] = _Answer(parse(text), texts[i] + FOLLOW_UP_MARK + text, 2, latency + extra)
        return answers

    async def _score(self, batch: list[str]) -> list[LabelRecord]:
        prompts, params = completion_request(self.config, self.prompt, self.format, batch)
        start = time.monotonic()
        choices = await self.llm.complete(prompts, **params)
        latency = time.monotonic() - start
        records = []
        for caption, choice in zip(batch, choices, strict=True):
            top = _first_top_logprobs(choice)
            value = soft_label(top) if top is not None else None
            records.append(
                self._label_record(
                    caption,
                    _Answer(value, json.dumps(top if top is not None else choice), 1, latency),
                    failure="neither FOO nor BAR among the first token's top log-probabilities",
                )
            )
        return records

    # --- records ----------------------------------------------------------------------------

    def _common(self, status: str, failure: str | None = None) -> dict[str, Any]:
        return {
            "run_id": self.config.run_id,
            "prompt_version_id": self.prompt.id,
            "goal": self.prompt.goal,
            "prompt_sha256": self.prompt.sha256,
            "model": self.config.model,
            "mode": self.config.mode,
            "status": status,
            "failure": failure if status != "ok" else None,
            "created_at": datetime.now(UTC),
        }

    def _label_record(
        self, caption: str, answer: _Answer, failure: str = "no <label> tag naming FOO or BAR"
    ) -> LabelRecord:
        status = "ok" if answer.value is not None else "parse_failure"
        return LabelRecord(
            caption=caption,
            value=answer.value,
            raw=answer.raw,
            latency_s=answer.latency_s,
            llm_calls=answer.llm_calls,
            **self._common(status, failure),
        )

    def _emit(self, records: Sequence[Record]) -> None:
        # The sink first: a label the learner has used is always on record.
        self.sink.write(records)
        for record in records:
            if record.status == "ok":
                self.stats.labelled += 1
            elif record.status == "parse_failure":
                self.stats.parse_failures += 1
            else:
                self.stats.rejected += 1
        labelled = [
            r
            for r in records
            if r.status == "ok" and not (r.kind == "label" and r.caption in self.overridden)
        ]
        if labelled:
            self.publish(labelled)

    async def _pause(self, seconds: float, event: asyncio.Event | None = None) -> None:
        """Sleep until ``seconds`` pass, ``event`` is set, or the annotator stops.

        Not ``asyncio.wait_for``: in Python 3.11 it can swallow a cancellation that arrives as
        the event fires, which left dispatchers running after ``stop``.
        """
        waiters = [asyncio.ensure_future(e.wait()) for e in (self._stopping, event) if e]
        try:
            await asyncio.wait(waiters, timeout=seconds, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for waiter in waiters:
                waiter.cancel()


def generate_params(config: AnnotatorConfig) -> dict[str, Any]:
    return {"temperature": config.temperature, "max_tokens": config.max_tokens}


def completion_request(
    config: AnnotatorConfig, prompt: PromptSpec, fmt: ChatFormat, captions: list[str]
) -> tuple[list[str], dict[str, Any]]:
    """The ``/v1/completions`` prompts and parameters of a first ask about ``captions``: what
    the annotator sends, and what bench/annotator.py's plain load test must send too."""
    if config.mode == "score":
        prefix = "<label>"
        params = {"max_tokens": 1, "temperature": 0.0, "logprobs": config.top_logprobs}
    else:
        prefix, params = "", generate_params(config)
    return [fmt.prompt(prompt.messages(caption=c), answer_prefix=prefix) for c in captions], params


def _first_top_logprobs(choice: dict[str, Any]) -> dict[str, float] | None:
    logprobs = choice.get("logprobs")
    if not isinstance(logprobs, dict):
        return None
    top = logprobs.get("top_logprobs")
    if not isinstance(top, list) or not top or not isinstance(top[0], dict):
        return None
    if not all(isinstance(v, int | float) for v in top[0].values()):
        return None
    return top[0]


def say(message: str) -> None:
    print(f"[oni] annotator: {message}", file=sys.stderr, flush=True)
