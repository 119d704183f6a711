"""The annotator against a misbehaving LLM server (a test double: real HTTP, chosen faults).

Each test runs the real asyncio annotator in-process; the last ones run it as its own process,
and inside a real training run.
"""

import asyncio
import json
import os
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.doubles.misbehaving_llm_server import MisbehavingLLMServer
from trainer.annotator.annotator import Annotator, AnnotatorConfig
from trainer.annotator.process import AnnotatorLabelSource
from trainer.annotator.sink import JsonlLabelSink, Record

GOLD, WALL, DOOR = "You find 5 gold pieces.", "It's a wall.", "That door is closed."


@pytest.fixture
def server() -> MisbehavingLLMServer:
    with MisbehavingLLMServer() as double:
        yield double


def config(server: MisbehavingLLMServer, **overrides: object) -> AnnotatorConfig:
    return AnnotatorConfig(url=server.url, model=server.model, timeout_s=1.0, **overrides)


class Harness:
    """Runs one annotator until a condition holds (or a deadline passes)."""

    def __init__(self, cfg: AnnotatorConfig, sink_path: Path) -> None:
        self.published: list[Record] = []
        self.sink_path = sink_path
        self.annotator = Annotator(cfg, JsonlLabelSink(sink_path), self.published.extend)
        self.annotator.client.backoff_s = 0.05

    def records(self) -> list[dict]:
        if not self.sink_path.exists():
            return []
        return [json.loads(line) for line in self.sink_path.read_text().splitlines()]

    async def run_until(
        self, condition: Callable[["Harness"], bool], offers: dict[str, int], timeout: float = 15
    ) -> bool:
        task = asyncio.create_task(self.annotator.run())
        self.annotator.offer(offers)
        deadline = time.monotonic() + timeout
        while not condition(self) and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        self.annotator.stop()
        await task
        return condition(self)


def run(harness: Harness, condition: Callable[[Harness], bool], offers: dict[str, int]) -> bool:
    return asyncio.run(harness.run_until(condition, offers))


def labelled(n: int) -> Callable[[Harness], bool]:
    return lambda h: len(h.published) >= n


@pytest.mark.parametrize("endpoint", ["completions", "chat"])
def test_labels_arrive_once_per_caption(
    server: MisbehavingLLMServer, tmp_path: Path, endpoint: str
) -> None:
    harness = Harness(config(server, endpoint=endpoint), tmp_path / "labels.jsonl")
    assert run(harness, labelled(2), {GOLD: 5, WALL: 1})
    assert {r.caption: r.value for r in harness.published} == {GOLD: 1.0, WALL: 0.0}
    records = harness.records()
    assert [r["status"] for r in records] == ["ok", "ok"]
    assert all(r["model"] == server.model and r["latency_s"] >= 0 for r in records)
    # Offering the same captions again sends nothing: they are answered.
    harness.annotator.offer({GOLD: 3, WALL: 3})
    assert len(harness.annotator.queue) == 0
    assert server.requests == 2 and harness.annotator.stats.duplicate_sends == 0


def test_score_mode_stores_soft_labels_from_logprobs(
    server: MisbehavingLLMServer, tmp_path: Path
) -> None:
    harness = Harness(config(server, mode="score"), tmp_path / "labels.jsonl")
    assert run(harness, labelled(2), {GOLD: 1, WALL: 1})
    values = {r.caption: r.value for r in harness.published}
    assert values[GOLD] == pytest.approx(0.9) and values[WALL] == pytest.approx(0.1)
    assert all(p.endswith("<label>") for p in server.prompts)


@pytest.mark.parametrize("mode", ["generate", "score"])
def test_garbage_answers_are_recorded_as_failures_never_as_labels(
    server: MisbehavingLLMServer, tmp_path: Path, mode: str
) -> None:
    server.mode = "garbage"
    harness = Harness(config(server, mode=mode), tmp_path / "labels.jsonl")
    assert run(harness, lambda h: len(h.records()) >= 3, {GOLD: 1, WALL: 1, DOOR: 1})
    assert harness.published == []
    records = harness.records()
    assert {r["status"] for r in records} == {"parse_failure"}
    assert all(r["value"] is None and r["failure"] for r in records)
    stats = harness.annotator.stats
    assert stats.parse_failures == 3 and stats.labelled == 0
    if mode == "generate":  # one follow-up question each, in the same conversation
        assert stats.follow_ups == 3 and {r["llm_calls"] for r in records} == {2}
        assert len(server.prompts) == 6
    else:  # a forward pass is always an answer; nothing to ask again
        assert stats.follow_ups == 0 and len(server.prompts) == 3


def faults_that_fail_a_batch(cfg: AnnotatorConfig) -> int:
    """Failed requests in a row that leave at least one batch without an answer whatever the
    timing: with c batches in flight and k attempts each, c(k - 1) + 1. Fewer may all be absorbed
    by retries (a loaded machine can stall the client past the breaker's cool-down)."""
    return cfg.concurrency * cfg.retries + 1


@pytest.mark.parametrize("fault", ["http500", "truncated", "timeout"])
def test_server_faults_requeue_then_recover(
    server: MisbehavingLLMServer, tmp_path: Path, fault: str
) -> None:
    cfg = config(server)
    faults = faults_that_fail_a_batch(cfg)
    server.fail_next(faults, fault)
    harness = Harness(cfg, tmp_path / "labels.jsonl")
    breaker = harness.annotator.client.breaker
    breaker.base_cooldown_s = breaker.cooldown_s = 0.2  # the probes after it opens come sooner

    def broken_then_fixed(h: Harness) -> bool:
        if server.failing_left:  # no answer has arrived yet: nothing may be recorded
            assert h.published == [] and h.records() == []
        return len(h.published) >= 2

    assert run(harness, broken_then_fixed, {GOLD: 1, WALL: 1})
    stats = harness.annotator.snapshot()
    assert stats["failed_batches"] >= 1 and stats["queue_requeued"] >= 1
    assert stats["server_failed_attempts"] == faults and stats["breaker_times_opened"] >= 1
    assert stats["labelled"] == 2 and stats["duplicate_sends"] == 0
    assert [r["status"] for r in harness.records()] == ["ok", "ok"]


def test_annotator_waits_for_a_server_that_is_down_and_connects_when_it_comes_up(
    server: MisbehavingLLMServer, tmp_path: Path
) -> None:
    server.stop()  # connection refused
    harness = Harness(config(server), tmp_path / "labels.jsonl")
    restarted = []

    def come_back(h: Harness) -> bool:
        if not restarted and h.annotator.client.stats.failed_attempts >= 3:
            assert not h.annotator.connected
            server.start()
            restarted.append(True)
        return len(h.published) >= 1

    assert run(harness, come_back, {GOLD: 1})
    assert harness.annotator.client.breaker.times_opened >= 1


def test_slow_answers_keep_several_requests_in_flight(
    server: MisbehavingLLMServer, tmp_path: Path
) -> None:
    server.mode, server.delay_s = "slow", 0.4
    harness = Harness(config(server, concurrency=4), tmp_path / "labels.jsonl")
    in_flight: list[int] = []

    def watch(h: Harness) -> bool:
        in_flight.append(len(h.annotator.queue.in_flight))
        return len(h.published) >= 4

    assert run(harness, watch, {GOLD: 1, WALL: 1, DOOR: 1, "You hear a door open.": 1})
    assert max(in_flight) == 4


def test_pairs_are_drawn_again_and_trained_on_again_but_asked_once(
    server: MisbehavingLLMServer, tmp_path: Path
) -> None:
    """The paper's ranking regime: pairs with replacement from every occurrence. A pair drawn
    again enters the training list again with its stored answer, in either order; the LLM hears
    each unordered pair of different captions once, and an identical pair is a free tie."""
    harness = Harness(config(server, annotate="pairs"), tmp_path / "labels.jsonl")

    def keep_offering(h: Harness) -> bool:
        h.annotator.offer({GOLD: 1, WALL: 1})  # one learner batch: 10 more draws
        return len(h.published) >= 60

    assert run(harness, keep_offering, {GOLD: 1, WALL: 1})
    published = [(r.caption_a, r.caption_b, r.preference) for r in harness.published]
    for a, b, preference in published:
        assert preference == (0 if a == b else (1 if a == GOLD else 2))
    drawn = Counter((a, b) for a, b, _ in published)
    assert {(GOLD, WALL), (WALL, GOLD), (GOLD, GOLD), (WALL, WALL)} <= drawn.keys()
    assert len(server.prompts) == 1  # {GOLD, WALL}, asked once
    records = harness.records()  # one record per answer: the LLM's, and the two free ties
    assert sorted(tuple(sorted((r["caption_a"], r["caption_b"]))) for r in records) == sorted(
        [(GOLD, GOLD), (WALL, WALL), tuple(sorted((GOLD, WALL)))]
    )
    assert [r["llm_calls"] for r in records if r["caption_a"] == r["caption_b"]] == [0, 0]
    assert harness.annotator.stats.reused_pairs == len(published) - len(records)
    # A resumed run takes the answers back from its sink: still nothing asked twice.
    resumed = Harness(config(server, annotate="pairs"), tmp_path / "labels.jsonl")
    resumed.annotator.resume()
    assert run(resumed, keep_offering, {GOLD: 1, WALL: 1})
    assert len(server.prompts) == 1 and len(resumed.records()) == len(records)


def test_resume_reloads_answers_and_does_not_ask_again(
    server: MisbehavingLLMServer, tmp_path: Path
) -> None:
    path = tmp_path / "labels.jsonl"
    assert run(Harness(config(server), path), labelled(2), {GOLD: 1, WALL: 1})
    asked = server.requests
    second = Harness(config(server), path)
    second.annotator.resume()
    assert {r.caption: r.value for r in second.published} == {GOLD: 1.0, WALL: 0.0}
    assert run(second, labelled(3), {GOLD: 1, WALL: 1, DOOR: 1})
    assert server.requests == asked + 1 and Counter(server.prompts).most_common(1)[0][1] == 1


def test_annotator_process_labels_without_blocking_the_caller(
    server: MisbehavingLLMServer, tmp_path: Path
) -> None:
    source = AnnotatorLabelSource(config(server), tmp_path / "labels.jsonl")
    try:
        start = time.perf_counter()
        source.offer({GOLD: 2, WALL: 1})
        source.poll()  # the learner's calls return at once, whatever the annotator is doing
        assert time.perf_counter() - start < 0.05
        labels: dict[str, float] = {}
        deadline = time.monotonic() + 60
        while len(labels) < 2 and time.monotonic() < deadline:
            labels.update(source.poll())
            time.sleep(0.05)
        assert labels == {GOLD: 1.0, WALL: 0.0}
        time.sleep(1.5)
        source.poll()
        stats = source.stats()
        assert stats["oni_annotator_labelled"] == 2 and stats["oni_annotator_alive"] == 1
    finally:
        source.close()
    assert not source.process.is_alive()


def test_training_goes_on_while_the_server_fails_and_uses_labels_once_it_recovers(
    server: MisbehavingLLMServer, tmp_path: Path
) -> None:
    in_flight = 2
    server.fail_next(faults_that_fail_a_batch(config(server, concurrency=in_flight)))
    command = [
        sys.executable, "-m", "backend.cli", "train", "--out", str(tmp_path), "--steps", "10000",
        "--method", "retrieval", "--beta", "0.5", "--preset", "small", "--workers", "1",
        "--max-episode-steps", "300", "--label-source", "llm", "--llm-url", server.url,
        "--llm-model", server.model, "--llm-mode", "score", "--llm-timeout-s", "2",
        "--llm-concurrency", str(in_flight),
    ]  # fmt: skip
    proc = subprocess.Popen(
        command,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        output, _ = proc.communicate(timeout=200)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, output[-3000:]
    assert server.failing_left == 0, "the annotator never asked the failing server"
    assert "annotator: stopped:" in output, "the annotator was killed, not stopped"
    stats = train_records(tmp_path)
    assert stats[-1]["oni_annotator_failed_batches"] >= 1
    assert stats[-1]["oni_annotator_labelled"] > 0
    assert max(r["oni_intrinsic_reward_mean"] for r in stats) > 0
    records = [json.loads(line) for line in (tmp_path / "labels.jsonl").read_text().splitlines()]
    assert records and {r["status"] for r in records} == {"ok"}
    captions = [r["caption"] for r in records]
    assert len(captions) == len(set(captions)), "a caption was annotated twice"


def train_records(out: Path) -> list[dict]:
    path = out / "metrics.jsonl"
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    return [r for r in map(json.loads, lines) if r["kind"] == "train"]
