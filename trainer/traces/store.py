"""Episode traces on disk: the format the recorder writes, the learner adds rewards to, and the
backend reads for the run page's episode viewer.

A trace is a few files under the run's ``traces/`` folder, named by the episode's id:

* ``<id>.npz``: ``chars`` and ``colors`` (uint8 / int8, frames x 24 x 80) of every terminal
  frame, the reset's first; per step (frame 1 onwards) ``actions``, ``r_env`` and ``counts``
  (N(c) of the step's caption). Compressed: consecutive screens differ in a few cells.
* ``<id>.json``: the episode: every frame's captions (``--More--`` pages included), how it ended,
  its stats. Written last and renamed into place, so a trace exists once its ``.json`` does.
* ``<id>.rewards.jsonl``: r_int and the total reward of its steps, which only the learner
  computes (or ``oni eval`` from a checkpoint's reward model); lines of
  ``{"steps": [...], "r_int": [...], "total": [...]}``, appended as batches come.
"""

from __future__ import annotations

import json
import math
import os
import re
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def trace_id(prefix: str, episode: int) -> str:
    """``w003-000012``: episode 12 of rollout worker 3; ``eval-000002`` for ``oni eval``."""
    return f"{prefix}-{episode:06d}"


def worker_prefix(worker: int) -> str:
    return f"w{worker:03d}"


def check_id(name: str) -> str:
    if not _ID.match(name):
        raise ValueError(f"not a trace id: {name!r}")
    return name


@dataclass
class EpisodeRecord:
    """A whole episode as the recorder collected it, ready to write."""

    id: str
    source: str  # "train" or "eval"
    chars: list[np.ndarray]
    colors: list[np.ndarray]
    captions: list[list[str]]  # per frame
    actions: list[int]  # per step
    r_env: list[float]
    counts: list[float]
    end: str = ""  # "death", "success", "truncated"
    death_cause: str | None = None  # NetHack's own words: "killed by a jackal"
    stats: dict[str, float] | None = None
    nethack_seeds: tuple[int, int] | None = None


def write_episode(directory: Path, record: EpisodeRecord) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    arrays = {
        "chars": np.stack(record.chars).astype(np.uint8),
        "colors": np.stack(record.colors).astype(np.int8),
        "actions": np.asarray(record.actions, dtype=np.int16),
        "r_env": np.asarray(record.r_env, dtype=np.float32),
        "counts": np.asarray(record.counts, dtype=np.float32),
    }
    # An .npz as np.savez_compressed writes it, but at deflate level 3, not 6: a quarter of the
    # time (0.013 against 0.05 ms a frame, measured here) for 65 instead of 38 bytes a frame; the
    # rollout worker that writes it steps no env meanwhile.
    path = directory / f"{record.id}.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=3) as archive:
        for name, array in arrays.items():
            with archive.open(f"{name}.npy", "w") as f:
                np.lib.format.write_array(f, array)
    meta = {
        "id": record.id,
        "source": record.source,
        "steps": len(record.actions),
        "end": record.end,
        "death_cause": record.death_cause,
        "return_env": float(sum(record.r_env)),
        "stats": record.stats or {},
        "nethack_seeds": list(record.nethack_seeds) if record.nethack_seeds else None,
        "captions": record.captions,
    }
    tmp = directory / f".{record.id}.json.tmp"
    tmp.write_text(json.dumps(meta))
    os.replace(tmp, directory / f"{record.id}.json")


def append_rewards(
    directory: Path, trace: str, steps: Iterable[int], r_int: Iterable[float],
    total: Iterable[float],
) -> None:  # fmt: skip
    line = json.dumps({
        "steps": [int(s) for s in steps],
        "r_int": [round(float(x), 6) for x in r_int],
        "total": [round(float(x), 6) for x in total],
    })  # fmt: skip
    with (directory / f"{trace}.rewards.jsonl").open("a") as f:
        f.write(line + "\n")  # one write per line: a crash leaves whole lines


def append_tagged_rewards(
    directory: Path, tags: np.ndarray, r_int: np.ndarray, total: np.ndarray
) -> int:
    """Append the rewards of a batch's traced steps. ``tags`` is (..., 3): (worker, episode,
    step) of the trace step each reward belongs to, worker -1 for untraced steps (the recorder's
    ``trace_tag``). Returns the number of steps written."""
    tags = tags.reshape(-1, 3)
    traced = tags[:, 0] >= 0
    if not traced.any():
        return 0
    tags = tags[traced].astype(np.int64)
    r_int, total = r_int.reshape(-1)[traced], total.reshape(-1)[traced]
    directory.mkdir(parents=True, exist_ok=True)
    for worker, episode in {(int(w), int(e)) for w, e, _ in tags}:
        rows = (tags[:, 0] == worker) & (tags[:, 1] == episode)
        trace = trace_id(worker_prefix(worker), episode)
        append_rewards(directory, trace, tags[rows, 2], r_int[rows], total[rows])
    return int(traced.sum())


def last_episode(directory: Path, prefix: str) -> int:
    """The highest episode number any file of ``prefix`` has (0 for none): a resumed trainer,
    or another `oni eval`, numbers on from there instead of appending to an old trace's rewards."""
    numbers = [
        int(match[1]) for p in directory.glob(f"{prefix}-*")
        if (match := re.match(rf"{re.escape(prefix)}-(\d+)\.", p.name))
    ]  # fmt: skip
    return max(numbers, default=0)


def prune(directory: Path, prefix: str, keep: int) -> None:
    """Delete all but the newest ``keep`` complete traces whose id starts with ``prefix``."""
    ids = sorted(p.name[: -len(".json")] for p in directory.glob(f"{prefix}-*.json"))
    for old in ids[: max(0, len(ids) - keep)]:
        for suffix in (".json", ".npz", ".rewards.jsonl"):
            (directory / f"{old}{suffix}").unlink(missing_ok=True)


def _meta(path: Path) -> dict[str, Any]:
    """A trace's .json with ``modified``, when it was written; OSError once pruned."""
    meta = json.loads(path.read_text())
    meta["modified"] = path.stat().st_mtime
    return meta


def list_episodes(directory: Path) -> list[dict[str, Any]]:
    """The complete traces' summaries (everything but per-frame captions), newest first."""
    out = []
    for path in directory.glob("*.json"):
        try:
            meta = _meta(path)
        except (OSError, ValueError):
            continue  # pruned between glob and read
        meta.pop("captions", None)
        out.append(meta)
    return sorted(out, key=lambda m: m["modified"], reverse=True)


Rewards = list[float | None]  # per frame; frame 0 (the reset) has none


def _rewards(directory: Path, trace: str, steps: int) -> tuple[Rewards, Rewards]:
    r_int: Rewards = [None] * (steps + 1)
    total: Rewards = [None] * (steps + 1)
    path = directory / f"{trace}.rewards.jsonl"
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue  # a line still being written
            for s, ri, t in zip(row["steps"], row["r_int"], row["total"], strict=True):
                if 0 < s <= steps:
                    r_int[s], total[s] = ri, t
    return r_int, total


def read_episode(directory: Path, trace: str) -> dict[str, Any]:
    """A trace's per-step data (no frames): captions, actions, r_env, N(c), r_int, total, and
    ``modified``. Index 0 is the reset frame, which no step produced (its step fields are None)."""
    check_id(trace)
    meta = _meta(directory / f"{trace}.json")
    with np.load(directory / f"{trace}.npz") as arrays:
        actions = arrays["actions"].tolist()
        r_env = arrays["r_env"].tolist()
        counts = arrays["counts"].tolist()
    steps = len(actions)
    r_int, total = _rewards(directory, trace, steps)
    meta.update(
        frames=steps + 1,
        actions=[None, *actions],
        r_env=[None, *(_finite(x) for x in r_env)],
        counts=[None, *counts],
        r_int=r_int,
        total=total,
    )
    return meta


def read_frames(directory: Path, trace: str, start: int, count: int) -> dict[str, Any]:
    """Frames ``start`` .. ``start + count - 1``: each screen's 24 rows of text and colours."""
    check_id(trace)
    with np.load(directory / f"{trace}.npz") as arrays:
        chars = arrays["chars"][start : start + count]
        colors = arrays["colors"][start : start + count]
        total = len(arrays["chars"])
    return {
        "start": start,
        "total": total,
        "frames": [
            {
                "rows": [bytes(row).decode("latin-1") for row in screen],
                "colors": screen_colors.astype(int).tolist(),
            }
            for screen, screen_colors in zip(chars, colors, strict=True)
        ],
    }


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None
