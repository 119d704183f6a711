"""What watches a running trainer: the metrics recorder (metrics.jsonl, the progress line) and
the worker watchdog (a dead worker ends the run instead of hanging it)."""

import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import psutil
from sample_factory.algo.runners.runner import AlgoObserver, Runner
from sample_factory.algo.utils.misc import EPISODIC, TRAIN_STATS

from oni_core.run_layout import METRICS_FILE


class MetricsRecorder(AlgoObserver):
    """Writes episode and training stats to metrics.jsonl and prints a progress line.

    Training records carry the learner's scalars (losses and ONI's ``oni_*`` reward statistics) at
    most once per ``train_every_s``: every batch would be thousands of lines per run.
    """

    def __init__(
        self, out: Path, total_steps: int, every_s: float = 10.0, train_every_s: float = 2.0
    ) -> None:
        self.path = out / METRICS_FILE
        self.total_steps = total_steps
        self.every_s = every_s
        self.train_every_s = train_every_s
        self.last_train_record = -float("inf")
        self.pending_train: dict[str, Any] | None = None  # the newest, until written
        self.last_written_train: tuple[int, float] | None = None  # (env_step, wall_time)
        self.started = time.monotonic()
        self.last_print = 0.0
        self.start_steps: int | None = None

    def on_episode(self, runner: Runner, msg: dict, policy_id: int) -> None:
        record = {
            "kind": "episode",
            "env_step": runner.env_steps.get(policy_id, 0),
            "wall_time": time.time(),
            **{k: _scalar(v) for k, v in msg[EPISODIC].items() if k != "episode_extra_stats"},
            **{k: _scalar(v) for k, v in msg[EPISODIC].get("episode_extra_stats", {}).items()},
        }
        self._append(record)

    def on_train_stats(self, runner: Runner, msg: dict, policy_id: int) -> None:
        stats = {k: _scalar(v) for k, v in msg[TRAIN_STATS].items()}
        self.pending_train = {
            "kind": "train",
            "env_step": runner.env_steps.get(policy_id, 0),
            "wall_time": time.time(),
            **{k: v for k, v in stats.items() if isinstance(v, int | float)},
        }
        now = time.monotonic()
        if now - self.last_train_record >= self.train_every_s:
            self.last_train_record = now
            self._flush_train()

    def _flush_train(self) -> None:
        if self.pending_train is None:
            return
        record, self.pending_train = self.pending_train, None
        point = (record["env_step"], record["wall_time"])
        if self.last_written_train is not None:
            steps, seconds = (a - b for a, b in zip(point, self.last_written_train, strict=True))
            if seconds > 0:
                record["fps"] = steps / seconds  # since the previous train record
        self.last_written_train = point
        self._append(record)

    def _append(self, record: dict[str, Any]) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps(record) + "\n")

    def on_training_step(self, runner: Runner, training_iteration_since_resume: int) -> None:
        steps = sum(runner.env_steps.values())
        now = time.monotonic()
        if self.start_steps is None:
            self.start_steps = steps
        if now - self.last_print < self.every_s:
            return
        self.last_print = now
        fps = (steps - self.start_steps) / max(now - self.started, 1e-6)
        eta = (self.total_steps - steps) / fps if fps > 0 else float("inf")
        print(
            f"[oni] steps {steps:,}/{self.total_steps:,} ({100 * steps / self.total_steps:.1f}%)"
            f"  fps {fps:,.0f}  eta {_duration(eta)}",
            flush=True,
        )

    def on_stop(self, runner: Runner) -> None:
        self._flush_train()
        steps = sum(runner.env_steps.values())
        elapsed = time.monotonic() - self.started
        record = {
            "kind": "summary",
            "env_step": steps,
            "wall_time": time.time(),
            "steps_this_session": steps - (self.start_steps or 0),
            "seconds": elapsed,
            "fps": (steps - (self.start_steps or 0)) / max(elapsed, 1e-6),
        }
        self._append(record)


def _scalar(value: Any) -> Any:
    return value.item() if hasattr(value, "item") else value


def _duration(seconds: float) -> str:
    if seconds == float("inf"):
        return "?"
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m{secs:02d}s" if hours else f"{minutes}m{secs:02d}s"


class WorkerWatchdog(threading.Thread, AlgoObserver):
    """Sample Factory waits forever when a worker process dies; this makes the trainer exit 1.

    Armed once the workers are up (``on_start``); disarmed when the runner itself begins stopping
    (``on_stop``), since then the workers exit on purpose.
    """

    def __init__(self, poll_s: float = 1.0) -> None:
        super().__init__(name="oni-watchdog", daemon=True)
        self.poll_s = poll_s
        self.stopping = threading.Event()

    def on_start(self, runner: Runner) -> None:
        self.start()

    def on_stop(self, runner: Runner) -> None:
        self.stopping.set()

    def run(self) -> None:
        me = psutil.Process()
        watched: dict[int, psutil.Process] = {}
        while not self.stopping.wait(self.poll_s):
            for child in me.children(recursive=False):
                watched.setdefault(child.pid, child)
            for pid, child in list(watched.items()):
                if self.stopping.is_set():
                    return
                try:
                    dead = child.status() == psutil.STATUS_ZOMBIE
                except psutil.NoSuchProcess:
                    dead = True
                if dead:
                    print(
                        f"[oni] error: worker process {pid} died; stopping the run "
                        "(Sample Factory would wait for it forever)",
                        file=sys.stderr,
                        flush=True,
                    )
                    for other in me.children(recursive=True):
                        other.kill()
                    os._exit(1)
