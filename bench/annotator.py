"""Annotator throughput against the server's own maximum, measured in one run.

    OMP_NUM_THREADS=1 .venv/bin/python bench/annotator.py --captions 60

1. Plain load test: the same kind of requests the annotator makes (one caption per prompt, the
   shipped default prompt), sent straight to the server by N concurrent loops, for N in
   ``--load-concurrency``; the best captions/s is the server's maximum.
2. The annotator (queue, dispatchers, parsing, sink) labels the same captions against the same
   server: captions/s from the first offer to the last label. (llama.cpp reuses only the prompt
   prefix shared with the previous request, the template, so a caption is never served from a
   cache the second time.)
3. Duplicate sends: every prompt the annotator's HTTP client sent, counted by caption.

By default it starts the embedded llama.cpp server (SmolLM2) on a free port; ``--url`` and
``--model`` point it at a running server instead (e.g. vLLM on a GPU machine).
"""

import argparse
import asyncio
import json
import socket
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import httpx

from bench.corpus import corpus_captions
from oni_core.run_layout import LABELS_FILE
from trainer.annotator.annotator import Annotator, AnnotatorConfig, completion_request
from trainer.annotator.client import LLMClient
from trainer.annotator.prompts import PromptSpec, chat_format_for
from trainer.annotator.sink import JsonlLabelSink
from trainer.llm_server import start_embedded_server


def first_captions(n: int) -> list[str]:
    captions = corpus_captions(non_empty=True)
    if len(captions) < n:
        sys.exit(f"--captions: the corpus has only {len(captions)} non-empty captions")
    return captions[:n]


async def load_test(cfg: AnnotatorConfig, captions: list[str], concurrency: int) -> float:
    """Captions/s of ``concurrency`` loops sending one prompt each, back to back."""
    spec = PromptSpec.shipped(cfg.goal, "label")
    fmt = chat_format_for(cfg.model, cfg.chat_format)
    prompts, params = completion_request(cfg, spec, fmt, captions)
    pending = list(prompts)
    client = LLMClient(cfg.url, cfg.model, timeout_s=cfg.timeout_s)

    async def loop() -> None:
        while pending:
            await client.complete([pending.pop()], **params)

    start = time.perf_counter()
    await asyncio.gather(*(loop() for _ in range(concurrency)))
    elapsed = time.perf_counter() - start
    await client.aclose()
    return len(prompts) / elapsed


async def annotator_run(cfg: AnnotatorConfig, captions: list[str]) -> tuple[float, int, int]:
    """(captions/s, captions labelled or failed, duplicate sends)."""
    sent: Counter[str] = Counter()

    async def count_prompts(request: httpx.Request) -> None:
        if request.url.path.endswith("/completions"):
            prompt = json.loads(request.content)["prompt"]
            sent.update([prompt] if isinstance(prompt, str) else prompt)

    with tempfile.TemporaryDirectory() as tmp:
        published: list = []
        annotator = Annotator(cfg, JsonlLabelSink(Path(tmp) / LABELS_FILE), published.extend)
        annotator.client.http.event_hooks["request"].append(count_prompts)
        task = asyncio.create_task(annotator.run())
        while not annotator.connected:
            await asyncio.sleep(0.05)
        start = time.perf_counter()
        annotator.offer({c: 1 for c in captions})
        while annotator.stats.labelled + annotator.stats.parse_failures < len(captions):
            await asyncio.sleep(0.01)
            # The learner offers the same captions again on every batch: none may be resent.
            annotator.offer({c: 1 for c in captions[::7]})
        elapsed = time.perf_counter() - start
        annotator.stop()
        await task
    duplicates = sum(n - 1 for n in sent.values() if n > 1)
    return len(captions) / elapsed, annotator.stats.labelled, duplicates


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--captions", type=int, default=60, help="captions per measurement")
    parser.add_argument("--mode", default="score", choices=["score", "generate"])
    parser.add_argument("--max-tokens", type=int, default=256, help="generate mode only")
    parser.add_argument("--concurrency", type=int, default=2, help="annotator requests in flight")
    parser.add_argument("--load-concurrency", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--url", help="a running server (default: start the embedded one)")
    parser.add_argument("--model", default=None)
    args = parser.parse_args()

    server = None
    if args.url is None:
        log = Path(tempfile.mkdtemp()) / "llm-server.log"
        server = start_embedded_server(log, port=free_port())
        print(f"starting the embedded server (log {log}) ...", file=sys.stderr)
        server.wait_until_ready(120)
    url, model = (server.url, server.model) if server else (args.url, args.model)
    if model is None:
        sys.exit("--model is required with --url")
    cfg = AnnotatorConfig(
        url=url, model=model, mode=args.mode, max_tokens=args.max_tokens,
        concurrency=args.concurrency, batch_size=1,
    )  # fmt: skip
    captions = first_captions(args.captions + 1)
    try:
        # The first request pays for loading the shared prompt prefix into llama.cpp's cache.
        asyncio.run(load_test(cfg, captions[-1:], 1))
        loads = {}
        for n in args.load_concurrency:
            print(f"load test, {n} in flight ...", file=sys.stderr)
            loads[n] = asyncio.run(load_test(cfg, captions[: args.captions], n))
        print("annotator ...", file=sys.stderr)
        rate, labelled, duplicates = asyncio.run(annotator_run(cfg, captions[: args.captions]))
    finally:
        if server:
            server.stop()

    best = max(loads, key=loads.__getitem__)
    print(f"\nserver {model} at {url}, mode {args.mode}, {args.captions} captions per run\n")
    print("| measurement | requests in flight | captions/s | ratio to server max |")
    print("|---|---|---|---|")
    for n, value in loads.items():
        print(f"| plain load test | {n} | {value:.2f} | {value / loads[best]:.2f} |")
    print(f"| annotator | {args.concurrency} | {rate:.2f} | {rate / loads[best]:.2f} |")
    print(f"\nlabelled {labelled}/{args.captions}, duplicate sends {duplicates}")


if __name__ == "__main__":
    main()
