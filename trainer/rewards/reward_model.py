"""What ONI-classification and ONI-ranking share: a char-CNN reward model trained online.

Both methods fit a logit s to a soft binary target t with binary cross-entropy,

    L = -E[ t log sigmoid(s) + (1 - t) log(1 - sigmoid(s)) ],

with s = f(c), t = y(c) for classification and s = r(a) - r(b), t = P(a > b) for ranking.
Adam, batch 256 (paper, appendix A.2); a batch is drawn uniformly with replacement.

The 25k rule (paper §3.1): while the dataset holds fewer than ``continuous_after`` examples, a
session of ``updates_per_arrival`` gradient steps follows each arrival of new examples (arrivals
during a session are coalesced into the next one); from then on one step per APPO update. The
paper runs the continuous phase in the learner's training thread; here one step of batch 256 on
the CPU takes 80-140 ms, which the learner would wait for after every APPO update
(docs/benchmarks.md measures both). Instead the feedback thread ("spare", ``priority``; by
default the kernel's idle class) runs that schedule on the cycles the agent leaves, and a floor
thread at normal priority takes the steps it has not whenever the model falls below ``floor``
steps per APPO update or the paper's schedule, whichever is fewer (pace.py says why).
add_labels / add_pairs append to the dataset themselves (a few array writes), so a checkpoint
taken right after them already holds every example received.

Weights reach ``rewards()`` by reference swap: after a session, a copy of the training model is
made under the model lock and bound to ``inference_model`` in one assignment. A published model is
never written to again, so ``rewards()`` reads the reference once, takes no lock, and every reward
batch is computed by one set of weights. Before publishing, the feedback thread scores the
captions the learner asked about under the previous model (``ScoreCache.warm``): the learner's
first batches under the new model are then cache hits rather than CNN forward passes. Until the
first update has finished nothing is published and ``rewards()`` returns zeros: a randomly
initialised model would otherwise hand out arbitrary intrinsic rewards from step 0 (the reference
code's defect #8).

Every 10th example, by a stable hash of its caption(s), is held out for validation, so an
example stays in the same split across restarts. Validation runs every ``val_every`` updates on at
most ``val_size`` held-out examples, so ``stats()`` itself costs nothing.
"""

import copy
import math
import threading
import time
import zlib
from collections.abc import Callable
from itertools import islice
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.pace import Pace
from trainer.rewards.table import LabelTable
from trainer.rewards.thread_priority import (
    check_priority,
    lower_this_threads_priority,
    phase_priority,
)

HELD_OUT_EVERY = 10
# Bounds the activation memory of one rewards() forward pass (about 64 MB per chunk).
INFERENCE_CHUNK = 1024
# On the CPU a training step convolves this many captions at a time, so that what its layers read
# and write stays near the core (~2 MB of activations a chunk, against ~10 MB for a step over
# 152 captions at once). The feedback thread runs on idle cycles, and on those compute is free
# but memory traffic is not: beside a reward-free trainer, a process in the idle class
# multiplying 256x256 matrices (in cache) cost it no FPS, one streaming 16 MB through ReLU cost
# it 17-20%. With the whole model run per chunk (938d5f8), chunks of 16 cost FPS less still and a
# classification step 2x the compute (docs/benchmarks.md).
TRAIN_CHUNK = 32


def is_held_out(*captions: str) -> bool:
    """Whether the example made of these captions (order ignored) is in the validation split.

    The blank message always trains: crc32 of nothing is 0, so the hash alone would hold out the
    caption the agent sees most, and a classifier never taught it scored the all-padding input
    helpful and paid it on up to 29% of a 1.5M-step run's steps (docs/rewards.md)."""
    if not any(captions):
        return False
    return zlib.crc32("\n".join(sorted(captions)).encode()) % HELD_OUT_EVERY == 0


def model_device(model: torch.nn.Module) -> torch.device:
    return next(model.parameters()).device


def distinct_rows(x: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """x[rows] as (distinct, inverse), distinct[inverse] == x[rows]: the rows of a batch drawn
    with replacement, each once. Batches drawn by the captions' occurrences repeat the frequent
    ones (a ranking batch of 512 captions drawn by their corpus counts held 51 distinct, a mixed
    classification batch of 256 held 152), and the model scores each caption once: the loss and
    its gradient are those of scoring every row, in 0.15x (ranking) and 0.63x (classification)
    of the step's time (bench/char_cnn.py)."""
    distinct, inverse = rows.unique(return_inverse=True)
    return x[distinct], inverse


def train_chunks(captions: torch.Tensor) -> list[torch.Tensor]:
    """Row indices of ``captions`` in chunks of TRAIN_CHUNK, shortest captions first: a chunk's
    forward costs what its longest caption needs (CharCNN.features)."""
    return list((captions != 0).sum(1).argsort().split(TRAIN_CHUNK))


def score_captions(model: CharCNN, x: torch.Tensor) -> torch.Tensor:
    """(N,) scores f(c) of (N, 256) encoded captions, on the CPU, computed on the model's device
    without autograd, in bounded chunks."""
    device = model_device(model)
    with torch.inference_mode():
        return torch.cat([model(chunk.to(device)).cpu() for chunk in x.split(INFERENCE_CHUNK)])


class ScoreCache:
    """f(c) per caption for the current inference model, so a caption the agent keeps seeing is
    scored once per published model rather than once per batch (a learner-time budget:
    docs/architecture.md allows the intrinsic reward 2% of it).

    ``get`` runs in the learner thread; ``warm`` in the feedback thread, which scores the captions
    of the current cache under a model it is about to publish. The lock guards only dict swaps and
    copies (microseconds), never a forward pass: the feedback thread may be descheduled at any
    moment, and the learner must not wait for it."""

    def __init__(self, max_size: int = 100_000, warm_size: int = 20_000) -> None:
        self.max_size = max_size
        self.warm_size = warm_size
        self.model: CharCNN | None = None
        self.scores: dict[str, float] = {}
        self._warmed: tuple[CharCNN, dict[str, float]] | None = None
        self._lock = threading.Lock()

    def warm(self, model: CharCNN) -> dict[str, float]:
        """Score the most recent captions under ``model`` for when it is published; returns
        those scores (the caller must not modify them)."""
        with self._lock:
            # The most recently added captions (dicts keep insertion order), without copying all.
            recent = list(islice(reversed(self.scores), self.warm_size))
        scores = score_captions(model, encode_captions(recent)).tolist()
        warmed = dict(zip(recent, scores, strict=True))
        with self._lock:
            self._warmed = (model, warmed)
        return warmed

    def extend_warmed(self, model: CharCNN, scores: dict[str, float]) -> None:
        """Add scores that a caller computed under ``model`` (not yet published) to what ``warm``
        gave it, in the order given, up to ``max_size``; beyond it ``get`` would drop the cache
        on its next call. Nothing is added if another model has been warmed since."""
        with self._lock:
            if self._warmed is None or self._warmed[0] is not model:
                return
            warmed = self._warmed[1]
            room = self.max_size - len(warmed)
            for caption in islice((c for c in scores if c not in warmed), max(room, 0)):
                warmed[caption] = scores[caption]

    def get(self, model: CharCNN, captions: list[str]) -> torch.Tensor:
        with self._lock:
            if model is not self.model or len(self.scores) > self.max_size:
                warmed = self._warmed
                self.model = model
                self.scores = warmed[1] if warmed is not None and warmed[0] is model else {}
                self._warmed = None
            scores = self.scores
        missing = [c for c in captions if c not in scores]
        if missing:
            new = score_captions(model, encode_captions(missing))
            with self._lock:
                scores.update(zip(missing, new.tolist(), strict=True))
        return torch.tensor([scores[c] for c in captions], dtype=torch.float32)


def held_out_metrics(
    logits: torch.Tensor, targets: torch.Tensor, decision_prob: float = 0.5
) -> tuple[float, float | None]:
    """(loss, accuracy) of validation_metrics; accuracy None when every target is a tie."""
    metrics = validation_metrics(logits, targets, decision_prob)
    return metrics["oni_rm_val_loss"], metrics.get("oni_rm_val_accuracy")


# The significance of the one-sided exact binomial test against chance. Being exact, it needs no
# minimum sample: at a coin flip's chance, 7 pairs all ranked right are the fewest that pass.
LEARNED_P = 0.01


def binomial_tail(k: int, n: int, p: float) -> float:
    """P(X >= k) for X ~ Binomial(n, p), summed in log space (n is at most a few thousand)."""
    if p >= 1.0:
        return 1.0 if k <= n else 0.0
    if k <= 0:
        return 1.0
    if p <= 0.0:
        return 0.0
    log_p, log_q, log_n = math.log(p), math.log1p(-p), math.lgamma(n + 1)
    terms = (
        log_n - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * log_p + (n - i) * log_q
        for i in range(k, n + 1)
    )
    return min(1.0, float(sum(math.exp(t) for t in terms)))


def validation_metrics(
    logits: torch.Tensor,
    targets: torch.Tensor,
    decision_prob: float = 0.5,
    chance: float | None = None,
) -> dict[str, float]:
    """What a held-out set says of a model fitted to soft targets t, as ``oni_rm_val_*`` keys.

    accuracy: sigmoid(s) > decision_prob taken as predicting t > 1/2, ties (t = 1/2) skipped;
    precision, recall (of the positives t > 1/2) and balanced accuracy, which a model answering
    "negative" everywhere cannot hide behind (its accuracy is the share of negatives);
    learned: 1 when the accuracy beats ``chance`` by a one-sided exact binomial test at
    p < LEARNED_P; absent when no example is decided. chance None: the better constant answer's
    accuracy on this sample, the majority's share ("negative" on a set of 95% negatives)."""
    metrics = {"oni_rm_val_loss": F.binary_cross_entropy_with_logits(logits, targets).item()}
    decided = targets != 0.5
    n = int(decided.sum())
    metrics["oni_rm_val_decided"] = float(n)
    if n == 0:
        return metrics
    predicted = torch.sigmoid(logits[decided]) > decision_prob
    truth = targets[decided] > 0.5
    correct = int((predicted == truth).sum())
    metrics["oni_rm_val_accuracy"] = correct / n
    positives, negatives = int(truth.sum()), int((~truth).sum())
    chance = max(positives, negatives) / n if chance is None else chance
    metrics["oni_rm_learned"] = float(binomial_tail(correct, n, chance) < LEARNED_P)
    true_positives = int((predicted & truth).sum())
    if predicted.any():
        metrics["oni_rm_val_precision"] = true_positives / int(predicted.sum())
    if positives:
        metrics["oni_rm_val_recall"] = true_positives / positives
    if positives and negatives:
        true_negatives = int((~predicted & ~truth).sum())
        metrics["oni_rm_val_balanced_accuracy"] = (
            true_positives / positives + true_negatives / negatives
        ) / 2
    return metrics


class GrowingTensor:
    """Rows appended in amortised O(1) (the capacity doubles); ``data`` views the filled rows."""

    def __init__(self, row_shape: tuple[int, ...], dtype: torch.dtype) -> None:
        self._buffer = torch.zeros((16, *row_shape), dtype=dtype)
        self.size = 0

    def append(self, rows: torch.Tensor) -> None:
        needed = self.size + len(rows)
        if needed > len(self._buffer):
            capacity = max(needed, 2 * len(self._buffer))
            grown = torch.zeros((capacity, *self._buffer.shape[1:]), dtype=self._buffer.dtype)
            grown[: self.size] = self._buffer[: self.size]
            self._buffer = grown
        self._buffer[self.size : needed] = rows
        self.size = needed

    @property
    def data(self) -> torch.Tensor:
        return self._buffer[: self.size]


class OnlineRewardModel(LabelTable):
    """Subclasses store their examples and define ``_sample``, ``_logits``, ``_reward``."""

    name: str  # each subclass's (IntrinsicReward.name)
    # validation_metrics' accuracy threshold on sigmoid(s), and the accuracy the verdict must beat
    # (None: the majority's share of each validation sample).
    decision_prob = 0.5
    chance: float | None = None

    def __init__(
        self,
        lr: float,
        continuous_after: int = 25_000,
        updates_per_arrival: int = 32,
        batch_size: int = 256,
        val_every: int = 32,
        val_size: int = 512,
        seed: int = 0,
        cpu_share: float = 1.0,
        priority: str = "idle",
        floor: float = 0.5,
        background: bool = True,
        device: str | torch.device = "cpu",
    ) -> None:
        """cpu_share: the feedback thread rests (1/cpu_share - 1) times as long as each session
        took. priority: its scheduling class (lower_this_threads_priority). floor: the fewest
        steps per APPO update (never more than the paper's schedule), taken at normal priority
        when spare cycles do not deliver them (pace.py). background=False: no threads, the
        caller runs update() (tests, offline training). device: where the model trains and
        scores (the policy's, trainer.methods); examples stay on the CPU and a batch is copied
        over per step."""
        super().__init__()
        if not 0 < cpu_share <= 1:
            raise ValueError(f"cpu_share must be in (0, 1], not {cpu_share}")
        self.priority = check_priority(priority)
        self.cpu_share = cpu_share
        self.background = background
        self.continuous_after = continuous_after
        self.pace = Pace(per_arrival=updates_per_arrival, floor=floor)
        self.batch_size = batch_size
        self.val_every = val_every
        self.val_size = val_size
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.train_model = CharCNN().to(device)
        self.optimizer = torch.optim.Adam(self.train_model.parameters(), lr=lr)
        self.inference_model: CharCNN | None = None
        self.updates = 0
        self._rng = torch.Generator().manual_seed(seed)
        # Validation draws from its own stream, so that validating never changes which batches
        # training draws (and a resumed run's next step does not depend on it either).
        self._val_rng = torch.Generator().manual_seed(seed + 1)
        # _data_lock: the dataset and _rng (held for appends and batch copies only);
        # _model_lock: train_model, optimizer and the update counter (held for one step).
        self._data_lock = threading.Lock()
        self._model_lock = threading.Lock()
        self._publish_lock = threading.Lock()  # guards the two lines of a publish, nothing else
        self._published_version = 0
        self._spare_due = threading.Event()
        self._floor_due = threading.Event()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._floor_thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._floor_updates = 0  # steps the floor thread took
        # CPU seconds of the threads that trained (steps and validation) and that published
        # (copy, cache warm-up, a subclass's preparation): what the reward model costs the
        # machine, whichever thread paid.
        self._cpu_s = {"train": 0.0, "publish": 0.0}
        self._cpu_lock = threading.Lock()
        self._train_losses: list[float] = []
        self._metrics: dict[str, float] = {}
        self._last_sparsity = 0.0
        self._scores = ScoreCache()
        self._trained_state = self._training_state()
        # The experience: occurrences of each caption in the learner's batches, counted when a
        # subclass reads them (counts_experience: ranking's normalisation, classification's
        # batches by occurrence). Its lock is held for dict writes and one copy only.
        self.counts_experience = False
        self._experience: dict[str, float] = {}
        self._experience_lock = threading.Lock()

    # -- subclass interface ---------------------------------------------------------------------

    def dataset_size(self) -> int:
        """Examples received so far (train + held out): what the 25k rule counts."""
        raise NotImplementedError

    def _sample(self, held_out: bool, n: int) -> tuple[torch.Tensor, ...] | None:
        """Up to n examples as (inputs..., targets): a training batch drawn with replacement, or
        distinct held-out examples for validation; None while there are none. Called with
        _data_lock held."""
        raise NotImplementedError

    def _logits_of(self, scores: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        """The loss's logits from the scores f(c) of a batch's distinct captions and the
        batch's ``index`` into them (distinct_rows)."""
        raise NotImplementedError

    def _logits(self, model: CharCNN, inputs: tuple[torch.Tensor, ...]) -> torch.Tensor:
        captions, index = inputs
        return self._logits_of(model(captions), index)

    def _reward(
        self, model: CharCNN, scores: torch.Tensor, occurrences: np.ndarray | None
    ) -> np.ndarray:
        """r_int from ``model``'s scores f(c) of the captions of one rewards() call, each of
        which occurs ``occurrences`` times in the learner's batch (None: once each)."""
        raise NotImplementedError

    def _prepare(self, model: CharCNN, warmed: dict[str, float]) -> None:
        """Called in the publishing thread just before ``model`` becomes the one rewards()
        uses, with the scores the cache warmed for it (ranking takes its statistics here)."""

    def _load_examples(self, state: dict[str, Any]) -> None:
        """Rebuild the dataset from a checkpoint (both locks held; ``table`` already loaded)."""
        raise NotImplementedError

    # -- the IntrinsicReward protocol -----------------------------------------------------------

    def rewards(self, captions: list[str], occurrences: np.ndarray | None = None) -> np.ndarray:
        self._raise_feedback_error()
        if self.counts_experience:
            self._experienced(captions, [1] * len(captions) if occurrences is None
                              else occurrences.tolist())  # fmt: skip
        model = self.inference_model  # read once: a concurrent publish cannot mix weights
        if model is None or not captions:
            r = np.zeros(len(captions), dtype=np.float32)
        else:
            r = self._reward(model, self._scores.get(model, captions), occurrences)
        self._last_sparsity = float((r > 0).mean()) if len(r) else 0.0
        return r

    def _experienced(self, captions: list[str], counts: list[int]) -> None:
        """The learner scored ``captions``, each occurring ``counts`` times in its batch."""
        with self._experience_lock:
            for caption, n in zip(captions, counts, strict=True):
                self._experience[caption] = self._experience.get(caption, 0.0) + n

    def stats(self) -> dict[str, float]:
        self._raise_feedback_error()
        return {
            **super().stats(),
            **self._metrics,
            "oni_rm_updates": float(self.updates),
            "oni_rm_floor_updates": float(self._floor_updates),
            "oni_rm_train_cpu_s": self._cpu_s["train"],
            "oni_rm_publish_cpu_s": self._cpu_s["publish"],
            "oni_reward_sparsity": self._last_sparsity,
        }

    def appo_update(self) -> None:
        """One APPO update has been made (learner thread): the clock of the paper's continuous
        phase and of the floor."""
        size = self.dataset_size()
        if not self.background or size == 0:
            return
        spare_due, floor_due = self.pace.appo_update(self.updates, size >= self.continuous_after)
        if spare_due:
            self._spare_due.set()
        if floor_due:
            self._floor_due.set()

    def close(self) -> None:
        self._stopping.set()
        self._spare_due.set()
        self._floor_due.set()
        for thread in (self._thread, self._floor_thread):
            if thread is not None:
                thread.join()
        self._thread = self._floor_thread = None

    def state_dict(self) -> dict[str, Any]:
        # The training state after the last finished step, copied by that step: taking the model
        # lock here would make the learner's checkpoint wait for a gradient step of a thread that
        # runs only on spare cycles. The examples are always the current ones.
        with self._data_lock:
            table = super().state_dict()
        with self._experience_lock:
            experience = dict(self._experience)
        return {**table, **self._trained_state, "experience": experience}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        with self._model_lock, self._data_lock:
            super().load_state_dict(state)
            self._experience = dict(state.get("experience", {}))  # absent before it was kept
            self._load_examples(state)
            self.train_model.load_state_dict(state["model"])
            self.optimizer.load_state_dict(state["optimizer"])
            self.updates = state["updates"]
            self._rng.set_state(state["rng"])
        self._trained_state = self._training_state()  # no feedback thread runs yet
        if self.updates > 0:
            self._publish()
        if self._continuous():
            self._start_threads()  # the continuous phase resumes without waiting for labels

    # -- training -------------------------------------------------------------------------------

    def update(self, steps: int, give_way: Callable[[], bool] = lambda: False) -> int:
        """Run up to ``steps`` gradient steps (fewer while there is no training data, or once
        ``give_way()`` says so), then publish the weights; returns the steps run. Called by the
        feedback and floor threads, and by tests.

        Each gradient is computed on a scratch copy of the weights outside the model lock, which
        is held only to copy them in and to apply the step: the feedback thread, in the kernel's
        idle class, can be descheduled for minutes mid-step on a busy machine, and the floor
        thread must never wait for it. A gradient of weights that the other thread has stepped
        meanwhile is dropped and computed again from the new ones."""
        trained = 0
        scratch: CharCNN | None = None
        cpu = time.thread_time()
        while trained < steps and not self._stopping.is_set() and not give_way():
            with self._data_lock:
                batch = self._sample(held_out=False, n=self.batch_size)
            if batch is None:
                break
            with self._model_lock:
                if scratch is None:
                    scratch = copy.deepcopy(self.train_model)
                else:
                    scratch.load_state_dict(self.train_model.state_dict())
                version = self.updates
            loss = self._gradient(scratch, *self._to_model(batch))
            with self._model_lock:
                if self.updates != version:
                    continue  # stale: the other thread stepped these weights meanwhile
                for param, computed in zip(
                    self.train_model.parameters(), scratch.parameters(), strict=True
                ):
                    param.grad = computed.grad
                self.optimizer.step()
                self.updates += 1
                self._train_losses.append(loss)
                losses = None
                if self.updates % self.val_every == 0:
                    losses, self._train_losses = self._train_losses, []
                    scratch.load_state_dict(self.train_model.state_dict())
                self._trained_state = self._training_state()
            trained += 1
            if losses is not None:
                self._validate(scratch, losses)  # the weights just stepped, outside the lock
        self._spent("train", cpu)
        if trained:
            self._publish()
        return trained

    def _gradient(
        self, model: CharCNN, captions: torch.Tensor, index: torch.Tensor, targets: torch.Tensor
    ) -> float:
        """The batch's loss, its gradient left in ``model``'s ``.grad``. On the CPU the
        convolutions run on TRAIN_CHUNK captions at a time, shortest first (a chunk's cost
        follows its longest caption), in two passes: the conv features without the graph, the
        head and the loss once over all of them (which leaves the head's gradient and the loss's
        gradient with respect to the features), then each chunk's convolutions again and their
        backward from that gradient. The chain rule makes the sum over chunks the gradient of
        the whole batch. The second conv forward costs compute, which the idle cycles have; the
        chunks save memory traffic, which they do not, and the head, most of the weights,
        runs once a step rather than once a chunk (TRAIN_CHUNK)."""
        model.zero_grad(set_to_none=True)
        if model_device(model).type != "cpu":
            logits = self._logits(model, (captions, index))
            loss = F.binary_cross_entropy_with_logits(logits, targets)
            loss.backward()
            return loss.item()
        chunks = train_chunks(captions)
        with torch.no_grad():
            features = torch.cat([model.features(captions[rows]) for rows in chunks])
        features.requires_grad_()
        in_captions_order = torch.cat(chunks).argsort()
        scores = model.head_scores(features)[in_captions_order]
        loss = F.binary_cross_entropy_with_logits(self._logits_of(scores, index), targets)
        loss.backward()
        assert features.grad is not None
        grads = features.grad.split([len(rows) for rows in chunks])
        for rows, grad in zip(chunks, grads, strict=True):
            model.features(captions[rows]).backward(grad)
        return loss.item()

    def _spent(self, kind: str, since: float) -> None:
        """Add this thread's CPU time since ``since`` (``time.thread_time()``) to ``kind``."""
        with self._cpu_lock:
            self._cpu_s[kind] += time.thread_time() - since

    def _publish(self) -> None:
        """Make the current training weights the ones rewards() uses. Both threads publish;
        a copy older than the one already published (its thread was descheduled while warming)
        is dropped, so the inference model never steps back."""
        cpu = time.thread_time()
        with self._model_lock:
            model = copy.deepcopy(self.train_model).eval()
            version = self.updates
        self._prepare(model, self._scores.warm(model))
        with self._publish_lock:
            if version > self._published_version:
                self._published_version = version
                self.inference_model = model
        self._spent("publish", cpu)

    def _training_state(self) -> dict[str, Any]:
        """Copies of what a resumed run needs to take the same next step (model lock held, or
        no feedback thread yet; takes the data lock)."""
        with self._data_lock:
            rng = self._rng.get_state()
        return {
            "model": copy.deepcopy(self.train_model.state_dict()),
            "optimizer": copy.deepcopy(self.optimizer.state_dict()),
            "updates": self.updates,
            "rng": rng,
        }

    def _validate(self, model: CharCNN, losses: list[float]) -> None:
        """Training loss since the last validation, and the held-out metrics of ``model``."""
        metrics = {**self._metrics, "oni_rm_loss": float(np.mean(losses))}
        with self._data_lock:
            batch = self._sample(held_out=True, n=self.val_size)
        if batch is not None:
            *inputs, targets = self._to_model(batch)
            with torch.inference_mode():
                logits = self._logits(model, tuple(inputs)).cpu()
            metrics.update(
                validation_metrics(logits, targets.cpu(), self.decision_prob, self.chance)
            )
        self._metrics = metrics  # one assignment: stats() never sees a half-written dict

    def _to_model(self, batch: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, ...]:
        device = model_device(self.train_model)
        return tuple(t.to(device, non_blocking=True) for t in batch)

    def _draw(self, size: int, n: int, replace: bool = True) -> torch.Tensor:
        """min(n, size) row indices drawn uniformly, with replacement for training batches,
        without for validation, whose verdict counts distinct examples (data lock held)."""
        if replace:
            return torch.randint(size, (min(n, size),), generator=self._rng)
        return torch.randperm(size, generator=self._val_rng)[:n]

    # -- the feedback thread --------------------------------------------------------------------

    def _continuous(self) -> bool:
        return self.dataset_size() >= self.continuous_after

    def _examples_arrived(self) -> None:
        """Called by add_labels / add_pairs after appending: a session is due."""
        self._raise_feedback_error()
        self.pace.arrival(self.updates, self._continuous())
        self._start_threads()
        self._spare_due.set()

    def _start_threads(self) -> None:
        """Started lazily, from the learner's thread (whose normal priority the floor thread
        inherits), so that nothing runs before the learner process owns the method."""
        if self._thread is not None or not self.background:
            return
        self._thread = threading.Thread(
            target=self._guarded, args=(self._spare_loop,), name=f"oni-{self.name}-feedback"
        )
        self._floor_thread = threading.Thread(
            target=self._guarded, args=(self._floor_loop,), name=f"oni-{self.name}-floor"
        )
        for thread in (self._thread, self._floor_thread):
            thread.daemon = True
            thread.start()
        self._spare_due.set()

    def _guarded(self, loop: Callable[[], None]) -> None:
        try:
            loop()
        except BaseException as error:  # surfaced in the learner thread by the next call
            self._error = error
            self._stopping.set()

    def _spare_loop(self) -> None:
        """The paper's schedule, on the cycles the scheduling class ``priority`` gets."""
        scheduled = phase_priority(self.priority, continuous=False)
        lower_this_threads_priority(scheduled)
        while not self._stopping.is_set():
            continuous = self._continuous()
            wanted = phase_priority(self.priority, continuous)
            if wanted != scheduled:
                scheduled = wanted
                lower_this_threads_priority(scheduled)
            steps = self.pace.spare_steps(self.updates, continuous)
            if steps == 0:
                self._spare_due.wait()
                self._spare_due.clear()
                continue
            start = time.perf_counter()
            if self.update(steps, give_way=self._floor_is_due) == 0:
                if not self._floor_is_due():
                    self.pace.nothing_to_train(self.updates)  # only held-out examples so far
                continue
            busy = time.perf_counter() - start
            self._stopping.wait(busy * (1 / self.cpu_share - 1))

    def _floor_is_due(self) -> bool:
        return self.pace.floor_steps(self.updates) > 0

    def _floor_loop(self) -> None:
        """At normal priority: the steps the spare thread fell behind by, chunk by chunk."""
        while not self._stopping.is_set():
            self._floor_due.wait()
            self._floor_due.clear()
            steps = self.pace.floor_steps(self.updates)
            if steps == 0:
                continue
            taken = self.update(steps)
            if taken == 0 and not self._stopping.is_set():
                self.pace.nothing_to_train(self.updates)
            self.pace.took(taken)
            self._floor_updates += taken
            self._spare_due.set()  # caught up: a session still pending is the spare thread's again

    def _raise_feedback_error(self) -> None:
        if self._error is not None:
            raise RuntimeError(f"{self.name} reward-model feedback thread failed") from self._error
