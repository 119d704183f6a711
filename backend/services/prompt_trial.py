"""Trying a draft prompt: the configured LLM labels a few captions with it; nothing is saved.

The draft goes through the trainer's own annotator (the same rendering, chat format, strict
parsing and follow-up question a run uses), so what the author sees is what a run would record.
Without ``captions`` the trial takes the most seen captions in SQL: they earn most of the reward,
and successive drafts are compared on the same captions.
"""

import asyncio
import time
from collections.abc import Sequence
from typing import TypedDict

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Caption, Goal, Label
from backend.schemas.prompts import PromptTrialIn, PromptTrialOut, PromptTrialResult
from backend.services.errors import FieldError
from backend.services.ingest import caption_hash
from backend.services.llm_check import probe
from backend.services.prompts import production_version
from backend.settings import Settings, llm_key
from oni_core.annotations import Preference
from oni_core.templates import validate_template
from trainer.annotator.annotator import Annotator, AnnotatorConfig
from trainer.annotator.client import LLMClient
from trainer.annotator.prompts import PromptSpec
from trainer.annotator.sink import Record

DEFAULT_SAMPLE = 8
CONNECT_TIMEOUT_S = 10.0  # the most a trial waits for /models; its own timeout covers answers


class LLMUnavailable(Exception):
    """No LLM to ask: none configured, or it does not answer (a 503 naming llm_url)."""


class _TrialSink:
    """Keeps the annotator's records in memory and says when every caption has one."""

    def __init__(self, captions: list[str]) -> None:
        self.waiting = set(captions)
        self.records: dict[str, Record] = {}
        self.done = asyncio.Event()

    def write(self, records: Sequence[Record]) -> None:
        for record in records:
            if record.kind == "label":
                self.records[record.caption] = record
                self.waiting.discard(record.caption)
        if not self.waiting:
            self.done.set()

    def previous_labels(self, prompt_sha256: str, model: str) -> dict[str, float | None]:
        return {}

    def previous_pairs(self, prompt_sha256: str, model: str) -> dict[tuple[str, str], Preference]:
        return {}


def try_prompt(session: Session, spec: PromptTrialIn, settings: Settings) -> PromptTrialOut:
    goal = session.scalar(select(Goal).where(Goal.name == spec.goal))
    if goal is None:
        raise FieldError("goal", f"goal {spec.goal!r} does not exist", 404)
    try:
        validate_template(spec.template, spec.kind)
    except ValueError as err:
        raise FieldError("template", str(err)) from err
    if settings.llm_url is None:
        raise LLMUnavailable("no LLM server is configured (llm_url, ONI_LLM_URL, is unset)")
    captions = spec.captions or _most_seen(session, spec.sample or DEFAULT_SAMPLE)
    if not captions:
        raise FieldError("sample", "no captions stored yet to sample from; give captions")
    # The LLM may take a minute: no transaction stays open (or SQLite snapshot pinned) meanwhile.
    session.rollback()
    # Busy is not down: llama.cpp answers /models between a run's completions, so a trial waits
    # its turn in the queue (up to its timeout); only a server that refuses or errs is a 503.
    key = llm_key(settings)
    server = probe(settings.llm_url, min(CONNECT_TIMEOUT_S, settings.llm_probe_timeout_s), key)
    if server.state == "down":
        raise LLMUnavailable(
            f"the LLM server at llm_url {settings.llm_url} does not answer: {server.detail}"
        )

    prompt = PromptSpec(
        goal=spec.goal, kind=spec.kind, system_prompt=spec.system_prompt, template=spec.template
    )
    config = AnnotatorConfig(
        url=settings.llm_url,
        model=settings.llm_model,
        goal=spec.goal,
        mode=spec.mode,
        max_tokens=spec.max_tokens,
        timeout_s=spec.timeout_s,
        retries=0,  # the trial's deadline bounds the waiting; the annotator requeues on failure
        prompt=prompt,
        api_key=key,
    )
    unique = list(dict.fromkeys(captions))
    records, timed_out = asyncio.run(_ask(config, unique, spec.timeout_s))

    # Beside each answer, the label runs get today: the promoted version's.
    production = production_version(session, spec.goal, spec.kind)
    current = production.id if production is not None else None
    known = _known_captions(session, unique, current, settings.llm_model)
    return PromptTrialOut(
        llm_url=settings.llm_url,
        model=settings.llm_model,
        mode=spec.mode,
        current_version_id=current,
        timed_out=timed_out,
        server_busy=server.state == "busy",
        results=[_result(c, records.get(c), known.get(c)) for c in unique],
    )


async def _ask(
    config: AnnotatorConfig, captions: list[str], timeout_s: float
) -> tuple[dict[str, Record], bool]:
    """The annotator's records per caption, and whether the deadline cut the trial short."""
    sink = _TrialSink(captions)
    client = LLMClient(
        config.url, config.model, config.timeout_s, config.retries, api_key=config.api_key
    )
    annotator = Annotator(config, sink, publish=lambda _records: None, client=client)
    deadline = time.monotonic() + timeout_s
    task = asyncio.create_task(annotator.run())
    annotator.offer(dict.fromkeys(captions, 1))
    try:
        await asyncio.wait_for(sink.done.wait(), max(0.0, deadline - time.monotonic()))
        timed_out = False
    except TimeoutError:
        timed_out = True
    annotator.stop()
    await task
    return sink.records, timed_out


def _most_seen(session: Session, n: int) -> list[str]:
    return list(
        session.scalars(
            select(Caption.text).order_by(Caption.seen.desc(), Caption.id.desc()).limit(n)
        )
    )


def _known_captions(
    session: Session, captions: list[str], version_id: int | None, model: str
) -> dict[str, tuple[int, Label | None]]:
    """Per caption SQL has: how often it was seen, and its label under ``version_id``."""
    by_hash = {caption_hash(c): c for c in captions}
    rows = session.execute(
        select(Caption.hash, Caption.seen, Label)
        .outerjoin(
            Label,
            (Label.caption_id == Caption.id)
            & (Label.prompt_version_id == version_id)
            & (Label.model == model),
        )
        .where(Caption.hash.in_(list(by_hash)))
    )
    return {by_hash[digest]: (seen, label) for digest, seen, label in rows}


class _CurrentLabel(TypedDict):
    current_label: float | None
    current_parse_status: str | None


def _result(
    caption: str, record: Record | None, known: tuple[int, Label | None] | None
) -> PromptTrialResult:
    seen, label = known if known is not None else (None, None)
    current: _CurrentLabel = {
        "current_label": label.value if label is not None else None,
        "current_parse_status": label.parse_status if label is not None else None,
    }
    if record is None:
        return PromptTrialResult(
            caption=caption, label=None, raw="", parse_status="no_answer", latency_ms=None,
            seen=seen, **current,
        )  # fmt: skip
    assert record.kind == "label"
    return PromptTrialResult(
        caption=caption,
        label=record.value,
        raw=record.raw,
        parse_status=record.status,
        latency_ms=record.latency_s * 1000,
        seen=seen,
        **current,
    )
