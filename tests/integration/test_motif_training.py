"""The offline Motif pipeline end to end: `oni motif train` on an annotator sink, then a short
`oni train --method motif` rewarded by the frozen model, each under a timeout."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from bench.corpus import corpus_captions
from tests.support.sink_records import pair_line

ONI = [sys.executable, "-m", "backend.cli"]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def oni(*args: str, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run([*ONI, *args], env=ENV, capture_output=True, text=True, timeout=timeout)


def write_sink(path: Path, n: int = 400) -> None:
    """An annotator sink whose preferences follow a fixed rule, plus a failure and a cut line."""
    captions = corpus_captions()[:199]
    rng = np.random.default_rng(0)
    records = []
    for _ in range(n):
        a, b = (str(c) for c in rng.choice(captions, 2))
        good_a, good_b = ("gold" in a or "kill" in a), ("gold" in b or "kill" in b)
        preference = 0 if good_a == good_b else 1 if good_a else 2
        records.append(pair_line(a, b, preference))
    records.append(pair_line("a", "b", None, status="parse_failure"))
    path.write_text("".join(r + "\n" for r in records) + records[0][:30])


def test_motif_train_then_rl_with_the_frozen_model(tmp_path: Path) -> None:
    sink, model = tmp_path / "labels.jsonl", tmp_path / "motif.pt"
    write_sink(sink)
    result = oni(
        "motif", "train", "--pairs", str(sink), "--out", str(model),
        "--steps", "20", "--batch-size", "32", "--lr", "1e-3", "--log-every", "10",
        timeout=60,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "[motif] 400 pairs" in result.stdout
    assert "step 10/20" in result.stdout and "step 20/20" in result.stdout
    assert f"wrote {model}" in result.stdout and model.is_file()

    out = tmp_path / "run"
    result = oni(
        "train", "--method", "motif", "--motif-model", str(model), "--label-source", "none",
        "--steps", "1500", "--preset", "small", "--workers", "1", "--max-episode-steps", "300",
        "--out", str(out),
        timeout=240,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    train_stats = [r for r in records if r["kind"] == "train"]
    assert train_stats, "no learner stats in metrics.jsonl"
    assert {"oni_intrinsic_reward_mean", "oni_reward_sparsity"} <= set(train_stats[-1])
    assert not (out / "labels.jsonl").exists()  # no LLM during RL


def test_motif_pairs_that_are_missing_or_empty_exit_2(tmp_path: Path) -> None:
    missing = oni(
        "motif", "train", "--pairs", str(tmp_path / "nope.jsonl"), "--out", str(tmp_path / "m.pt"),
        timeout=60,
    )  # fmt: skip
    assert (
        missing.returncode == 2 and "--pairs" in missing.stderr and "nope.jsonl" in missing.stderr
    )
    empty = tmp_path / "labels.jsonl"
    empty.write_text("")
    result = oni(
        "motif", "train", "--pairs", str(empty), "--out", str(tmp_path / "m.pt"), timeout=60
    )
    assert result.returncode == 2 and "no ok pair records" in result.stderr
    assert not (tmp_path / "m.pt").exists()


def test_method_motif_without_a_model_fails_before_training(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = oni(
        "train", "--method", "motif", "--label-source", "none", "--out", str(out), timeout=60
    )
    assert result.returncode == 2, result.stderr[-3000:]
    assert "--motif-model" in result.stderr
    assert not out.exists()
