"""Real Sample Factory training on NLE with the small preset, each run under a timeout."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import torch

ONI = [sys.executable, "-m", "backend.cli"]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}
TINY = [
    "--preset",
    "small",
    "--workers",
    "1",
    "--max-episode-steps",
    "300",
    "--save-every-sec",
    "5",
    "--label-source",
    "scripted",
]


def train(
    out: Path, *args: str, steps: int = 1500, timeout: float = 240
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*ONI, "train", "--out", str(out), "--steps", str(steps), *TINY, *args],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def records(out: Path, kind: str) -> list[dict]:
    lines = (out / "metrics.jsonl").read_text().splitlines()
    return [r for r in map(json.loads, lines) if r["kind"] == kind]


def latest_checkpoint(out: Path) -> dict:
    paths = sorted((out / "run" / "checkpoint_p0").glob("checkpoint_*.pth"))
    assert paths, "no checkpoint written"
    return torch.load(paths[-1], map_location="cpu", weights_only=False)


@pytest.mark.parametrize("task", ["score", "oracle", "staircase_lvl3", "staircase_lvl4"])
def test_short_run_of_every_task(tmp_path: Path, task: str) -> None:
    # On a Friday the 13th's clock (the host's date is one on 0.5% of days), which the rollout
    # workers' NetHack must read: the reset's caption says so.
    result = train(
        tmp_path, "--task", task, "--method", "retrieval", "--beta", "0.5",
        "--nethack-clock", "friday_13th",
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    captions = (tmp_path / "captions.jsonl").read_text()
    assert "Watch out!  Bad things can happen on Friday the 13th." in captions
    (summary,) = records(tmp_path, "summary")
    assert summary["env_step"] >= 1500
    episodes = records(tmp_path, "episode")
    assert episodes, "no episode finished"
    assert {"score", "dungeon_level", "gold", "scout", "kills", "success"} <= set(episodes[0])
    assert latest_checkpoint(tmp_path)["oni_reward"]["table"], "hash table stayed empty"
    train_stats = records(tmp_path, "train")
    assert train_stats, "no learner stats in metrics.jsonl"
    assert 0.0 <= train_stats[-1]["oni_label_coverage"] <= 1.0
    assert {"oni_intrinsic_reward_mean", "oni_reward_time_s", "policy_loss"} <= set(train_stats[-1])


@pytest.mark.parametrize("method", ["classification", "ranking", "ellm_bow"])
def test_short_run_of_every_reward_model_method(tmp_path: Path, method: str) -> None:
    result = train(tmp_path, "--method", method, steps=2000)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    state = latest_checkpoint(tmp_path)["oni_reward"]
    train_stats = records(tmp_path, "train")
    if method == "ellm_bow":  # no labels, no model: the reward is there from the first batch
        assert max(abs(r["oni_intrinsic_reward_mean"]) for r in train_stats) > 0
    else:  # scripted labels reached the reward model, which trained and was checkpointed
        assert state["updates"] > 0 and state["model"]
        assert "oni_reward_sparsity" in train_stats[-1]


def test_resume_continues_steps_and_hash_table(tmp_path: Path) -> None:
    first = train(tmp_path, "--method", "retrieval")
    assert first.returncode == 0, first.stderr[-3000:]
    table = latest_checkpoint(tmp_path)["oni_reward"]["table"]
    steps = latest_checkpoint(tmp_path)["env_steps"]

    second = train(tmp_path, "--method", "retrieval", steps=steps + 1500)
    assert second.returncode == 0, second.stderr[-3000:]
    resumed = latest_checkpoint(tmp_path)
    assert resumed["env_steps"] >= steps + 1500
    assert table.items() <= resumed["oni_reward"]["table"].items()
    first_summary, second_summary = records(tmp_path, "summary")
    assert second_summary["steps_this_session"] < second_summary["env_step"]


def start_training(out: Path) -> tuple[subprocess.Popen, list[psutil.Process]]:
    """A long run, once its Sample Factory workers are up: (trainer, its worker processes).

    Up means a training record: the learner has trained on what the rollout and inference
    workers produced. A metrics file alone can come before the last worker has started, and a
    worker killed while still starting exits only once it reaches ONI's code
    (trainer/lifetime.py), which on a loaded machine takes longer than the test waits."""
    proc = subprocess.Popen(
        [*ONI, "train", "--out", str(out), "--steps", "1e7", *TINY],
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not _has_train_record(out / "metrics.jsonl"):
        assert proc.poll() is None, proc.stdout.read()
        assert time.monotonic() < deadline, "training did not start"
        time.sleep(1)
    # Sample Factory's components are multiprocessing "spawn" children of the trainer.
    workers = [
        child
        for child in psutil.Process(proc.pid).children()
        if "spawn_main" in " ".join(child.cmdline())
    ]
    assert len(workers) >= 3, "expected learner, inference and rollout worker processes"
    return proc, workers


def _has_train_record(path: Path) -> bool:
    return path.exists() and '"kind": "train"' in path.read_text()


def kill_all(proc: subprocess.Popen, workers: list[psutil.Process]) -> None:
    for process in workers:
        with contextlib.suppress(psutil.NoSuchProcess):
            process.kill()
    if proc.poll() is None:
        proc.kill()


def test_dead_worker_fails_fast(tmp_path: Path) -> None:
    proc, workers = start_training(tmp_path)
    try:
        os.kill(workers[-1].pid, signal.SIGKILL)
        output, _ = proc.communicate(timeout=60)
    finally:
        kill_all(proc, workers)
    assert proc.returncode != 0
    assert "died" in output


def test_killed_trainer_leaves_no_worker_behind(tmp_path: Path) -> None:
    proc, workers = start_training(tmp_path)
    try:
        proc.kill()  # SIGKILL: nothing in the trainer gets to clean up
        proc.wait(timeout=10)
        _, alive = psutil.wait_procs(workers, timeout=10)
        assert not alive, f"orphaned workers still running: {[p.pid for p in alive]}"
    finally:
        kill_all(proc, workers)
