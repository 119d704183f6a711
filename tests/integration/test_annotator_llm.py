"""ONI-retrieval end to end with the real embedded LLM server (llama.cpp + SmolLM2-135M).

SmolLM2's labels carry no real signal; these tests assert the plumbing: answers arrive, become
records and labels, fill the hash table and turn into intrinsic reward.
"""

import asyncio
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from trainer.annotator.annotator import Annotator, AnnotatorConfig
from trainer.annotator.sink import JsonlLabelSink


def test_retrieval_training_with_the_embedded_server(llm_server, tmp_path: Path) -> None:
    out = tmp_path / "run"
    command = [
        sys.executable, "-m", "backend.cli", "train", "--out", str(out), "--steps", "12000",
        "--method", "retrieval", "--beta", "0.5", "--preset", "small", "--workers", "1",
        "--max-episode-steps", "300", "--save-every-sec", "5", "--label-source", "llm",
        "--llm-url", llm_server.url, "--llm-model", llm_server.model, "--llm-mode", "score",
        # The most frequent captions first: they come back in later batches and earn reward.
        "--annotation-order", "frequency",
    ]  # fmt: skip
    result = subprocess.run(
        command,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "annotator: connected" in result.stderr

    sink = out / "labels.jsonl"
    assert sink.exists(), "no annotation record in the sink\n" + result.stderr[-3000:]
    records = [json.loads(line) for line in sink.read_text().splitlines()]
    assert {r["model"] for r in records} == {llm_server.model}
    labelled = {r["caption"]: r["value"] for r in records if r["status"] == "ok"}
    assert labelled, "no answer parsed"
    assert all(0.0 <= v <= 1.0 for v in labelled.values())  # P(FOO) from log-probabilities

    checkpoints = sorted((out / "run" / "checkpoint_p0").glob("checkpoint_*.pth"))
    table = torch.load(checkpoints[-1], map_location="cpu", weights_only=False)["oni_reward"]
    assert table["table"], "hash table stayed empty"
    assert table["table"].items() <= labelled.items()  # every label used is on record

    lines = (out / "metrics.jsonl").read_text().splitlines()
    train = [r for r in map(json.loads, lines) if r["kind"] == "train"]
    # Labels reached the learner's table and covered captions of later batches. (That a covered
    # caption with a positive label pays is the retrieval equation's unit test and the fault
    # test's deterministic server; SmolLM2's P(FOO) for the frequent captions may well be 0.)
    assert max(r["oni_label_coverage"] for r in train) > 0, train[-1]
    assert train[-1]["oni_annotator_duplicate_sends"] == 0


@pytest.mark.parametrize("endpoint", ["completions", "chat"])
def test_generate_mode_with_the_embedded_server(llm_server, tmp_path: Path, endpoint: str) -> None:
    cfg = AnnotatorConfig(
        url=llm_server.url, model=llm_server.model, endpoint=endpoint, max_tokens=48
    )
    published: list = []
    annotator = Annotator(cfg, JsonlLabelSink(tmp_path / "labels.jsonl"), published.extend)
    captions = {"You kill the newt!": 1, "It's a wall.": 1}

    async def run() -> None:
        task = asyncio.create_task(annotator.run())
        annotator.offer(captions)
        for _ in range(1200):
            if annotator.stats.labelled + annotator.stats.parse_failures == len(captions):
                break
            await asyncio.sleep(0.05)
        annotator.stop()
        await task

    asyncio.run(run())
    lines = (tmp_path / "labels.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    assert sorted(r["caption"] for r in records) == sorted(captions)
    for record in records:
        assert record["raw"], "the raw answer is kept"
        if record["status"] == "ok":
            assert record["value"] in (0.0, 1.0)
        else:  # a 135M model often ignores the format: asked once more, then recorded as such
            assert record["status"] == "parse_failure" and record["llm_calls"] == 2
    assert {r.caption for r in published} == {r["caption"] for r in records if r["status"] == "ok"}
