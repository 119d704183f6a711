"""The annotator's pure parts: queue, pair sampling, parsing, soft labels, breaker, prompts."""

import math
from collections import Counter

import pytest

from trainer.annotator.client import CircuitBreaker
from trainer.annotator.pairs import PairSampler
from trainer.annotator.parsing import (
    FIRST,
    SECOND,
    TIE,
    parse_label,
    parse_preference,
    soft_label,
)
from trainer.annotator.prompts import CHAT_FORMATS, PromptSpec, chat_format_for
from trainer.annotator.queue import AnnotationQueue


def test_lifo_queue_sends_newest_first_and_each_caption_once() -> None:
    queue = AnnotationQueue(order="lifo")
    queue.offer({"a": 1, "b": 1})
    queue.offer({"c": 1})
    assert queue.take(2) == ["c", "b"]
    queue.offer({"b": 5, "c": 5})  # in flight: never queued again
    assert queue.take(10) == ["a"]
    queue.finish(["a", "b", "c"])
    queue.offer({"a": 1, "b": 1, "c": 1})  # answered: never queued again
    assert len(queue) == 0
    assert queue.stats.offered == 3 and queue.stats.ignored == 5


def test_reoffer_refreshes_lifo_recency() -> None:
    queue = AnnotationQueue(order="lifo")
    queue.offer({"a": 1, "b": 1})
    queue.offer({"a": 1})
    assert queue.take(1) == ["a"]


def test_frequency_queue_sends_most_seen_first() -> None:
    queue = AnnotationQueue(order="frequency")
    queue.offer({"rare": 1, "common": 3, "mid": 2})
    queue.offer({"rare": 4})  # counts add up while waiting: rare is now seen 5 times
    assert queue.take(2) == ["rare", "common"]


def test_full_queue_drops_the_oldest_offer() -> None:
    queue = AnnotationQueue(max_size=2)
    queue.offer({"old": 1, "mid": 1, "new": 1})
    assert queue.stats.dropped == 1
    assert sorted(queue.take(5)) == ["mid", "new"]
    queue.offer({"old": 1})  # dropped captions may come back
    assert queue.take(1) == ["old"]


def test_requeue_returns_failed_batch_for_another_try() -> None:
    queue = AnnotationQueue()
    queue.offer({"a": 1, "b": 1})
    batch = queue.take(2)
    queue.requeue(batch)
    assert queue.stats.requeued == 2 and not queue.in_flight
    assert sorted(queue.take(2)) == ["a", "b"]


def test_queue_rejects_bad_settings() -> None:
    with pytest.raises(ValueError, match="order"):
        AnnotationQueue(order="fifo")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="max_size"):
        AnnotationQueue(max_size=0)


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("<knowledge>..</knowledge>\n<label> FOO </label>", 1.0),
        ("<label>[BAR]</label>", 0.0),
        ("<label>bar</label>", 0.0),
        ("<label> FOO </label> ... again <label>FOO</label>", 1.0),
        ("<label> [FOO/BAR] </label>", None),  # the echoed instruction names both
        ("<label>FOO</label> <label>BAR</label>", None),  # disagreeing tags
        ("The message is FOO.", None),  # no tag: the reference code would say FOO
        ("", None),
    ],
)
def test_label_parsing_is_strict(text: str, value: float | None) -> None:
    assert parse_label(text) == value


@pytest.mark.parametrize(
    ("text", "preference"),
    [
        ('... so ("best_description": 1)', FIRST),
        ('"best_description": 2', SECOND),
        ("best description: None", TIE),
        ('writing either ("best_description": 1), ("best_description": 2).', None),
        ("I like the first one.", None),
    ],
)
def test_preference_parsing_is_strict(text: str, preference: int | None) -> None:
    assert parse_preference(text) == preference


def test_soft_label_sums_label_pieces_of_split_tokens() -> None:
    top = {" FOO": math.log(0.3), "F": math.log(0.1), " BAR": math.log(0.2), " [": math.log(0.4)}
    assert soft_label(top) == pytest.approx(0.4 / 0.6)
    assert soft_label({" [": 0.0, " lorem": -1.0}) is None


def test_breaker_opens_after_failures_probes_then_closes() -> None:
    now = [0.0]
    breaker = CircuitBreaker(threshold=2, cooldown_s=1.0, max_cooldown_s=4.0, clock=lambda: now[0])
    breaker.failure()
    assert breaker.allow()
    breaker.failure()
    assert breaker.state == "open" and not breaker.allow()
    assert breaker.wait_s() == pytest.approx(1.0)
    now[0] = 1.0
    assert breaker.allow() and breaker.state == "half_open"
    assert not breaker.allow()  # one probe at a time
    breaker.failure()  # probe failed: open again, twice as long
    assert breaker.wait_s() == pytest.approx(2.0)
    now[0] = 3.0
    assert breaker.allow()
    breaker.success()
    assert breaker.state == "closed" and breaker.cooldown_s == 1.0 and breaker.times_opened == 2


def test_pairs_keep_the_natural_share_of_a_frequent_caption() -> None:
    """The paper's ranking ablation: pairs drawn with replacement from every occurrence. With the
    blank caption at 40% of occurrences, 1 - 0.6^2 = 64% of pairs contain it, over a whole run
    (the deduplicated sampler this replaces ran out of pairs with it within a few hundred)."""
    sampler = PairSampler(capacity=1000, seed=1, per_offer=1000, max_credit=1000)
    rare = {f"You see here {i} gold pieces.": 1 for i in range(60)}
    drawn: list[tuple[str, str]] = []
    for _ in range(100):  # 100 learner batches, 1k pairs each
        sampler.add({"": 40, **rare})
        drawn += sampler.sample(1000)
    assert len(drawn) == 100_000
    share = sum("" in pair for pair in drawn) / len(drawn)
    assert share == pytest.approx(1 - 0.6**2, abs=0.01)
    assert Counter(drawn)[("", "")] > 10_000  # identical pairs included, drawn again and again
    big = PairSampler(capacity=200, seed=3)
    big.add({"common": 9000, "rare": 1000})
    share = Counter(big.occurrences)["rare"] / len(big.occurrences)
    assert 0.03 < share < 0.2  # the reservoir keeps the natural 10% frequency


def test_pair_draws_are_paced_by_the_learner_and_answers_are_remembered() -> None:
    sampler = PairSampler(seed=0, per_offer=10, max_credit=25)
    assert sampler.sample(5) == []  # nothing seen yet
    sampler.add({"a": 1, "b": 1})
    assert len(sampler.sample(100)) == 10 and sampler.sample(100) == []  # 10 per learner batch
    for _ in range(5):
        sampler.add({"a": 1})
    assert len(sampler.sample(100)) == 25  # a slow annotator finds at most max_credit waiting
    sampler.remember("b", "a", 1)  # b preferred to a
    assert (sampler.known("b", "a"), sampler.known("a", "b")) == (1, 2)
    assert sampler.known("a", "c") is None
    faster = PairSampler(per_offer=40)
    for _ in range(30):
        faster.add({"a": 1})
    assert len(faster.sample(10_000)) == 20 * 40  # 20 batches' worth wait, whatever the pace


def test_prompt_renders_captions_verbatim_with_chat_format() -> None:
    spec = PromptSpec.shipped("default", "label")
    caption = "You see here {caption} and a {scroll}."
    messages = spec.messages(caption=caption)
    assert messages[0]["content"] == spec.system_prompt
    assert caption in messages[1]["content"] and "{caption}" not in spec.system_prompt
    text = CHAT_FORMATS["chatml"].prompt(messages, answer_prefix="<label>")
    assert text.endswith("<|im_start|>assistant\n<label>")
    assert chat_format_for("meta-llama/Llama-3.1-8B-Instruct").name == "llama3"
    assert chat_format_for("SmolLM2-135M-Instruct").name == "chatml"
    with pytest.raises(ValueError, match="goal"):
        PromptSpec.shipped("no-such-goal", "label")
    assert spec.sha256 != PromptSpec.shipped("gold", "label").sha256
