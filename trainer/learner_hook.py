"""ONI's hook into Sample Factory's learner: the intrinsic reward is added to each batch.

Sample Factory builds ``Learner(...)`` by name inside ``LearnerWorker.__init__`` in the parent
process, then hands the worker to the learner process. Rebinding that name (``install``) before the
runner is built is the one place where ONI substitutes its subclass; nothing else is patched.
"""

import hashlib
import json
import multiprocessing.util
import queue
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import sample_factory.algo.learning.learner_worker as learner_worker_module
import torch
from sample_factory.algo.learning.learner import Learner
from sample_factory.algo.utils.misc import TRAIN_STATS
from sample_factory.algo.utils.tensor_dict import TensorDict

from oni_core.run_layout import CAPTIONS_FILE, TRACES_DIR
from trainer.labels import LabelSource
from trainer.methods import make_label_source, make_method
from trainer.rewards.composite import RewardConfig, composite_reward, decode_captions
from trainer.traces.store import append_tagged_rewards

CHECKPOINT_KEY = "oni_reward"


class OniLearner(Learner):
    def init(self) -> Any:
        self.reward_cfg = RewardConfig(
            ext_coeff=self.cfg.oni_ext_coeff,
            beta=self.cfg.oni_beta,
            count_exponent=self.cfg.oni_count_exponent,
        )
        self.method = make_method(self.cfg)
        self.label_source: LabelSource | None = make_label_source(self.cfg)
        self.subsampler = LabelSubsampler(self.cfg.oni_label_subsample, self.cfg.seed)
        self.caption_counts = CaptionCounts(Path(self.cfg.train_dir) / CAPTIONS_FILE)
        self.traced_rewards = TracedRewards(Path(self.cfg.train_dir) / TRACES_DIR)
        # Sample Factory has no learner stop hook. Finalizers with an exit priority run when the
        # learner process exits, before multiprocessing terminates its daemonic children: the
        # annotator gets to stop cleanly (its last records whole) and the feedback thread ends.
        # Above 10: mp.Queue's own exit finalizers (priority 10) would stop its feeder thread
        # first, and the stop message would never leave.
        multiprocessing.util.Finalize(self, self._close_oni, exitpriority=100)
        self.oni_stats: dict[str, float] = {}
        self.cadence = RewardModelCadence()
        # The base init loads the checkpoint, which calls _load_state: the method must exist first.
        return super().init()

    def _close_oni(self) -> None:
        self.caption_counts.flush()
        self.traced_rewards.close()
        if self.label_source is not None:
            self.label_source.close()
        self.method.close()

    def _prepare_batch(self, batch: TensorDict) -> Any:
        start = time.perf_counter()
        with torch.no_grad():
            self._add_intrinsic_reward(batch)
        self.oni_stats["oni_reward_time_s"] = time.perf_counter() - start
        return super()._prepare_batch(batch)

    def _add_intrinsic_reward(self, batch: TensorDict) -> None:
        if self.label_source is not None:
            labels = self.subsampler.keep(self.label_source.poll())
            if labels:
                self.method.add_labels(labels)
            pairs = self.label_source.poll_pairs()
            if pairs:
                self.method.add_pairs(pairs)

        # The reward of step t belongs to the caption its action produced: the next observation's.
        # After a terminal step the next observation starts a new episode, so that step gets none.
        obs = batch["obs"]
        messages = obs["message"][:, 1:].cpu().numpy()
        counts = obs["caption_count"][:, 1:].cpu().numpy().reshape(messages.shape[:2])
        dones = batch["dones"].cpu().numpy().astype(bool)
        captions, inverse = decode_captions(messages)  # one lookup per unique caption
        occurrences = np.bincount(inverse.ravel(), minlength=len(captions))
        self.caption_counts.add(captions, occurrences)
        r_int = self.method.rewards(captions, occurrences)[inverse]
        r_int[dones] = 0.0

        env_rewards = batch["rewards"].cpu().numpy()
        total = composite_reward(self.reward_cfg, env_rewards, r_int, counts)
        batch["rewards"].copy_(torch.from_numpy(total))
        self.traced_rewards.add(obs["trace_tag"][:, 1:].cpu().numpy(), r_int, total)

        unlabelled = np.array([self.method.wants_annotation(c) for c in captions])
        if self.label_source is not None:
            if unlabelled.any():
                self.label_source.offer(
                    {
                        c: int(n)
                        for c, n, u in zip(captions, occurrences, unlabelled, strict=True)
                        if u
                    }
                )
            self.oni_stats.update(self.label_source.stats())
        self.oni_stats.update(
            oni_intrinsic_reward_mean=float(r_int.mean()),
            oni_unique_captions=float(len(captions)),
            oni_label_coverage=float(1.0 - unlabelled[inverse].mean()),
        )

    def train(self, batch: TensorDict) -> dict | None:
        stats = super().train(batch)
        self.cadence.appo_updates += 1
        self.method.appo_update()
        if stats is not None and TRAIN_STATS in stats:
            method_stats = self.method.stats()
            stats[TRAIN_STATS].update(self.oni_stats)
            stats[TRAIN_STATS].update(method_stats)
            if "oni_rm_updates" in method_stats:
                per_update = self.cadence.report(method_stats["oni_rm_updates"])
                if per_update is not None:
                    stats[TRAIN_STATS]["oni_rm_steps_per_update"] = per_update
        return stats

    def _record_summaries(self, train_loop_vars: Any) -> Any:
        """Sample Factory 2.1.1 reads ``mb.advantages`` for its summaries, which only its GAE path
        computes: with V-trace (the authors' APPO) the learner crashes at the first summary.
        Upstream fixed it by skipping adv_min/adv_max under V-trace (sample-factory PR #332, not
        in a release); so does this, with a stand-in tensor the summaries read and drop."""
        mb = train_loop_vars.mb
        if "advantages" in mb:
            return super()._record_summaries(train_loop_vars)
        mb["advantages"] = torch.zeros(1)
        try:
            stats = super()._record_summaries(train_loop_vars)
        finally:
            del mb["advantages"]
        for key in ("adv_min", "adv_max"):
            stats.pop(key, None)
        return stats

    def _get_checkpoint_dict(self) -> dict[str, Any]:
        checkpoint = super()._get_checkpoint_dict()
        checkpoint[CHECKPOINT_KEY] = self.method.state_dict()
        return checkpoint

    def _load_state(self, checkpoint_dict: dict[str, Any], load_progress: bool = True) -> None:
        super()._load_state(checkpoint_dict, load_progress)
        if CHECKPOINT_KEY in checkpoint_dict:
            self.method.load_state_dict(checkpoint_dict[CHECKPOINT_KEY])


class RewardModelCadence:
    """Reward-model gradient steps per APPO update between two train reports: the paper's
    continuous phase takes one step per update (``oni_rm_steps_per_update``)."""

    def __init__(self) -> None:
        self.appo_updates = 0
        self._rm_steps: float | None = None  # at the last report; None until the first

    def report(self, rm_steps: float) -> float | None:
        """The ratio since the last report (None at the first: a resumed run's model arrives
        with all its past steps), and start counting anew."""
        ratio = None
        if self._rm_steps is not None and self.appo_updates:
            ratio = (rm_steps - self._rm_steps) / self.appo_updates
        self._rm_steps, self.appo_updates = rm_steps, 0
        return ratio


class CaptionCounts:
    """How often the agent saw each caption, appended to captions.jsonl as one
    ``{"counts": {caption: n}}`` line at most every ``every_s`` (and at exit), for the reporter.

    The learner already has each batch's unique captions and their occurrences; adding them up
    is a dict update per unique caption, and the file sees one small write every few seconds.
    """

    def __init__(self, path: Path, every_s: float = 5.0) -> None:
        self.path = path
        self.every_s = every_s
        self.counts: Counter[str] = Counter()
        self.next_write = time.monotonic() + every_s

    def add(self, captions: list[str], occurrences: np.ndarray) -> None:
        for caption, n in zip(captions, occurrences.tolist(), strict=True):
            if caption:  # the empty message: a step without a caption
                self.counts[caption] += n
        if time.monotonic() >= self.next_write:
            self.flush()

    def flush(self) -> None:
        self.next_write = time.monotonic() + self.every_s
        if not self.counts:
            return
        line = json.dumps({"counts": self.counts}) + "\n"
        with self.path.open("a") as f:  # one write: a crash leaves whole lines
            f.write(line)
        self.counts = Counter()


class TracedRewards:
    """The rewards of a batch's recorded steps (trainer/traces/), appended to their traces by a
    thread of their own: the learner only masks its batch by the steps' ``trace_tag``."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.queue: queue.SimpleQueue[tuple[np.ndarray, ...] | None] = queue.SimpleQueue()
        self.thread = threading.Thread(target=self._write, name="oni-trace-rewards", daemon=True)
        self.thread.start()

    def add(self, tags: np.ndarray, r_int: np.ndarray, total: np.ndarray) -> None:
        tags = tags.reshape(-1, 3)
        traced = tags[:, 0] >= 0
        if traced.any():
            self.queue.put((tags[traced], r_int.reshape(-1)[traced], total.reshape(-1)[traced]))

    def _write(self) -> None:
        while (item := self.queue.get()) is not None:
            append_tagged_rewards(self.directory, *item)

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, then stop."""
        self.queue.put(None)
        self.thread.join(timeout_s)


class LabelSubsampler:
    """Keeps a fixed fraction of the LLM's labels (the paper's 0.1 / 0.01 ablation, §5).

    Which captions are kept depends on the caption and the run's seed: a discarded label stays
    discarded (and the annotator, which has answered it, never asks again), the same seed keeps
    the same captions, and the seeds of a group keep different ones, so the group's spread
    includes which captions happened to be kept.
    """

    def __init__(self, rate: float, seed: int) -> None:
        self.threshold = int(rate * 2**32)
        self.key = str(seed).encode()

    def keep(self, labels: dict[str, float]) -> dict[str, float]:
        if self.threshold >= 2**32:
            return labels
        return {c: v for c, v in labels.items() if self._bucket(c) < self.threshold}

    def _bucket(self, caption: str) -> int:
        digest = hashlib.blake2b(caption.encode(), digest_size=4, key=self.key).digest()
        return int.from_bytes(digest)


def install() -> None:
    learner_worker_module.Learner = OniLearner
