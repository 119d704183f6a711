"""The real embedded LLM server (llama.cpp with SmolLM2), once per test session."""

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.ports import free_port
from trainer.llm_server import LLMServerError, ServerProcess, start_embedded_server

LLM_READY_TIMEOUT_S = 120


@pytest.fixture(scope="session")
def llm_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    """The real embedded llama.cpp server (SmolLM2), once per session: `.url` ends in /v1."""
    log_path = tmp_path_factory.mktemp("llm-server") / "llm-server.log"
    try:
        server = start_embedded_server(log_path, port=free_port())
    except LLMServerError as err:
        # Fail, not skip: `make install` provides the server, so its absence is a bug.
        pytest.fail(f"embedded LLM server cannot start: {err}")
    try:
        try:
            server.wait_until_ready(LLM_READY_TIMEOUT_S)
        except (RuntimeError, TimeoutError) as err:
            pytest.fail(f"{err}\n--- {log_path} ---\n{server.log_tail(60)}")
        _warm_up(server, log_path.parent / "warm-up.jsonl")
        yield server
    finally:
        server.stop()


def _warm_up(server: ServerProcess, sink: Path) -> None:
    """One label request first: llama.cpp's first prompt pays for the shared template prefix
    (~7 s here), which would otherwise eat much of a short run's annotation time."""
    import asyncio

    from trainer.annotator.annotator import Annotator, AnnotatorConfig
    from trainer.annotator.sink import JsonlLabelSink

    config = AnnotatorConfig(url=server.url, model=server.model, mode="score")
    annotator = Annotator(config, JsonlLabelSink(sink), lambda _records: None)

    async def run() -> None:
        task = asyncio.create_task(annotator.run())
        annotator.offer({"Welcome to NetHack!": 1})
        for _ in range(1200):
            if annotator.stats.labelled + annotator.stats.parse_failures:
                break
            await asyncio.sleep(0.05)
        annotator.stop()
        await task

    asyncio.run(run())
