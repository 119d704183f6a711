"""Offline Motif (Klissarov-Doro et al. 2023; ONI paper §3.2, eq. motif_thresholding): the baseline
whose reward model is fitted before RL to a fixed dataset D of LLM pair preferences, then frozen.

    P(a > b) = sigmoid(r(a) - r(b))      r: the char-CNN, fitted as ONI-ranking fits it
    z(c) = (r(c) - mu_D) / sigma_D       mu_D, sigma_D: mean and std of r over D's training pairs
    r_int(c) = 1[z(c) > nu] * z(c)       nu: q-quantile of z over D's unique training captions

The model, loss and reward equation are ONI-ranking's (ranking.py, reward_model.py); what differs
is when the model learns (``oni motif train``, before RL) and where mu, sigma and nu come from. As
Motif's ``train_reward.py`` does:

- training: ``epochs`` (10) passes over a random 80% of the pairs in shuffled batches of
  ``batch_size`` (1024, the last one smaller), Adam lr 1e-5 (the README's command);
- mu, sigma: over both captions of every training pair, so frequency-weighted (Motif's
  ``reward_mean`` / ``reward_var``, a RunningMeanStd over all training pair rewards);
- nu: the empirical quantile (linear interpolation, as ``torch.quantile``) of z over the *unique*
  captions of the training pairs, at the level ``--nu-quantile`` (Motif's
  ``--eps_threshold_quantile``, 0.5 by default); 0 means no threshold (Motif's 0.0).

The statistics and the quantiles at levels 0.01 ... 0.99 are saved with the model and never
updated. Validation reports the loss and the accuracy on decided pairs (ties skipped) of the other
20%.
"""

import json
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from pydantic import ValidationError

from oni_core.annotations import PairLabelRecord
from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.normalisation import RunningMeanStd, ranking_reward
from trainer.rewards.ranking import PREFERENCE_TARGET, bradley_terry_logits
from trainer.rewards.reward_model import (
    ScoreCache,
    distinct_rows,
    held_out_metrics,
    score_captions,
)
from trainer.rewards.table import LabelTable

FORMAT = "oni-motif-2"
# Levels of the quantiles of z the file keeps: Motif's 0.05 ... 0.95 and the percentiles between.
QUANTILE_LEVELS = tuple(round(i / 100, 2) for i in range(1, 100))
# `oni motif train`'s defaults: the Motif README's train_reward.py command.
EPOCHS, BATCH_SIZE, LR = 10, 1024, 1e-5
# Validation during training uses at most this many held-out pairs; the final one uses them all.
PROGRESS_VAL_PAIRS = 2048

Pair = tuple[str, str, int]
Progress = Callable[[int, float, float | None], None]  # (step, train loss, val accuracy)


# -- the dataset ----------------------------------------------------------------------------------


def load_pair_records(paths: Iterable[Path]) -> list[PairLabelRecord]:
    """The ``ok`` pair records of annotator sinks (``labels.jsonl``), in file order.

    Label records and failed pairs are skipped. A line that is not a valid record raises
    ValueError naming the file and line, except a cut last line (no final newline), which is what
    a killed annotator leaves behind.
    """
    records = []
    for path in map(Path, paths):
        text = path.read_text()
        lines = text.splitlines()
        for number, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as err:
                if number == len(lines) and not text.endswith("\n"):
                    continue
                raise ValueError(f"{path}:{number}: not a JSON record ({err})") from None
            kind = record.get("kind") if isinstance(record, dict) else None
            if kind == "label":
                continue
            if kind != "pair":
                raise ValueError(f"{path}:{number}: kind {kind!r} is neither 'pair' nor 'label'")
            try:
                pair = PairLabelRecord.model_validate(record)
            except ValidationError as err:
                raise ValueError(f"{path}:{number}: not a pair record: {err}") from None
            if pair.status != "ok":
                continue
            if pair.preference is None:
                raise ValueError(f"{path}:{number}: an ok pair record without a preference")
            records.append(pair)
    return records


def pairs_of(records: list[PairLabelRecord]) -> list[Pair]:
    """(caption_a, caption_b, preference 0 tie / 1 a / 2 b) of each record (load_pair_records':
    each has a preference)."""
    pairs: list[Pair] = []
    for r in records:
        if r.preference is None:
            raise ValueError(
                f"a pair record without a preference: {r.caption_a!r}, {r.caption_b!r}"
            )
        pairs.append((r.caption_a, r.caption_b, r.preference))
    return pairs


def load_pairs(paths: Iterable[Path]) -> list[Pair]:
    """The pairs of every ok pair record of the files (load_pair_records)."""
    return pairs_of(load_pair_records(paths))


def pair_sources(records: list[PairLabelRecord]) -> dict[str, list[str]]:
    """Which LLMs, prompts and goals produced the records: a trained model's provenance."""
    return {
        "models": sorted({r.model for r in records}),
        "prompt_sha256": sorted({r.prompt_sha256 for r in records}),
        "goals": sorted({r.goal for r in records}),
    }


# -- training -------------------------------------------------------------------------------------


@dataclass
class MotifMetrics:
    pairs: int
    captions: int  # distinct
    train_pairs: int
    val_pairs: int
    train_captions: int  # distinct captions of the training pairs: the quantiles' population
    steps: int
    epochs: float  # steps as passes over the training pairs
    batch_size: int
    lr: float
    train_loss: float  # mean over the steps since the last validation
    val_loss: float | None  # None without held-out pairs
    val_accuracy: float | None  # also None when every held-out pair is a tie
    seconds: float
    # (level, quantile of z over the unique training captions) at QUANTILE_LEVELS: the thresholds.
    quantiles: list[tuple[float, float]]


def split_sizes(n_pairs: int, val_fraction: float) -> tuple[int, int]:
    """(training, validation) pair counts of a dataset of ``n_pairs``."""
    n_val = int(n_pairs * val_fraction)
    return n_pairs - n_val, n_val


def split_pairs(n_pairs: int, val_fraction: float, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(training, validation) indices of the pairs: a random split, fixed by the seed."""
    _, n_val = split_sizes(n_pairs, val_fraction)
    order = torch.randperm(n_pairs, generator=torch.Generator().manual_seed(seed))
    return order[n_val:], order[:n_val]


def total_steps(n_train: int, batch_size: int, epochs: int, steps: int | None) -> int:
    """Gradient steps of a fit: ``steps`` if given, else ``epochs`` passes of whole batches."""
    return steps if steps is not None else epochs * math.ceil(n_train / batch_size)


def _evaluate(
    model: CharCNN, x: torch.Tensor, index: torch.Tensor, targets: torch.Tensor
) -> tuple[float | None, float | None]:
    """Held-out (loss, accuracy) of the pairs ``index`` (rows of x), each caption scored once."""
    if len(index) == 0:
        return None, None
    rows = index.unique()
    scores = torch.zeros(len(x))
    model.eval()
    scores[rows] = score_captions(model, x[rows])
    model.train()
    return held_out_metrics(scores[index[:, 0]] - scores[index[:, 1]], targets)


def dataset_statistics(
    scores: np.ndarray, train_index: np.ndarray
) -> tuple[RunningMeanStd, list[tuple[float, float]]]:
    """Motif's statistics of a fitted model: mean and std of r over both captions of every training
    pair (so a caption counts as often as it occurs), and the quantiles of z = (r - mean) / std
    over the unique captions of the training pairs.

    ``scores`` is r of each caption, ``train_index`` the (n, 2) caption rows of the training pairs.
    """
    counts = np.bincount(train_index.ravel(), minlength=len(scores))
    stats = RunningMeanStd()
    stats.update(np.repeat(scores, counts))
    z = (scores[counts > 0] - stats.mean) / stats.std
    values = np.quantile(z, QUANTILE_LEVELS) if len(z) else np.zeros(len(QUANTILE_LEVELS))
    return stats, [(level, float(v)) for level, v in zip(QUANTILE_LEVELS, values, strict=True)]


def train_motif_model(
    pairs: list[Pair],
    *,
    epochs: int = EPOCHS,
    steps: int | None = None,
    lr: float = LR,
    batch_size: int = BATCH_SIZE,
    seed: int = 0,
    val_fraction: float = 0.2,
    eval_every: int | None = None,
    progress: Progress | None = None,
) -> tuple[dict[str, torch.Tensor], RunningMeanStd, MotifMetrics]:
    """Fit the Bradley-Terry char-CNN to ``pairs``; returns (weights, D's statistics of r, metrics).

    Training runs ``epochs`` passes over the training pairs, each in a fresh random order cut into
    batches of ``batch_size``; ``steps``, if given, replaces that count (passes continue as needed,
    a shorter fit for tests and benchmarks). ``progress`` is called every ``eval_every`` steps
    (default: once a pass) and after the last one.
    """
    if not 0 <= val_fraction < 1:
        raise ValueError(f"val_fraction must be in [0, 1), not {val_fraction}")
    started = time.monotonic()
    captions = list(dict.fromkeys(c for a, b, _ in pairs for c in (a, b)))
    row = {c: i for i, c in enumerate(captions)}
    x = encode_captions(captions)
    index = torch.tensor([(row[a], row[b]) for a, b, _ in pairs], dtype=torch.int64).reshape(-1, 2)
    targets = torch.tensor([PREFERENCE_TARGET[p] for *_, p in pairs], dtype=torch.float32)

    train, val = split_pairs(len(pairs), val_fraction, seed)
    n_train, n_val = len(train), len(val)
    rng = torch.Generator().manual_seed(seed + 1)  # the batches' order
    if n_train == 0:
        raise ValueError(f"no training pairs among {len(pairs)} (val_fraction {val_fraction})")
    progress_val = val[:PROGRESS_VAL_PAIRS]
    n_steps = total_steps(n_train, batch_size, epochs, steps)
    per_epoch = math.ceil(n_train / batch_size)
    eval_every = eval_every or per_epoch

    def batches() -> Iterable[torch.Tensor]:
        while True:  # one pass: every training pair once, in a fresh order (shuffle=True)
            yield from train[torch.randperm(n_train, generator=rng)].split(batch_size)

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = CharCNN()
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    losses: list[float] = []
    train_loss = float("nan")
    for step, drawn in zip(range(1, n_steps + 1), batches(), strict=False):
        loss = F.binary_cross_entropy_with_logits(
            bradley_terry_logits(model, *distinct_rows(x, index[drawn])), targets[drawn]
        )
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
        if step % eval_every == 0 or step == n_steps:
            train_loss = float(np.mean(losses))
            losses.clear()
            if progress is not None:
                _, accuracy = _evaluate(model, x, index[progress_val], targets[progress_val])
                progress(step, train_loss, accuracy)

    val_loss, val_accuracy = _evaluate(model, x, index[val], targets[val])
    model.eval()
    train_index = index[train].numpy()
    stats, quantiles = dataset_statistics(score_captions(model, x).double().numpy(), train_index)
    metrics = MotifMetrics(
        pairs=len(pairs),
        captions=len(captions),
        train_pairs=n_train,
        val_pairs=n_val,
        train_captions=len(np.unique(train_index)),
        steps=n_steps,
        epochs=n_steps / per_epoch,
        batch_size=batch_size,
        lr=lr,
        train_loss=train_loss,
        val_loss=val_loss,
        val_accuracy=val_accuracy,
        seconds=time.monotonic() - started,
        quantiles=quantiles,
    )
    return model.state_dict(), stats, metrics


# -- the saved model ------------------------------------------------------------------------------


@dataclass
class MotifModel:
    state: dict[str, torch.Tensor]
    stats: RunningMeanStd
    metrics: dict[str, Any]
    sources: dict[str, list[str]]

    def threshold(self, quantile: float) -> float:
        """nu for ``--nu-quantile``: the saved quantile of z at that level; 0 for no threshold."""
        if quantile == 0:
            return -math.inf
        for level, value in self.metrics["quantiles"]:
            if abs(level - quantile) < 1e-9:
                return value
        raise ValueError(
            f"--nu-quantile {quantile}: a Motif model keeps the quantiles of its normalised rewards"
            " at 0.01, 0.02, ..., 0.99 (or 0: no threshold)"
        )


def save_motif_model(
    path: Path,
    state: dict[str, torch.Tensor],
    stats: RunningMeanStd,
    metrics: MotifMetrics,
    sources: dict[str, list[str]],
) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "format": FORMAT,
            "model": state,
            "stats": asdict(stats),
            "metrics": asdict(metrics),
            "sources": sources,
        },
        path,
    )


def load_motif_model(path: Path) -> MotifModel:
    # weights_only: the file holds tensors and plain values, so no pickled code is ever run.
    saved = torch.load(path, map_location="cpu", weights_only=True)
    if isinstance(saved, dict) and saved.get("format") == "oni-motif-1":
        raise ValueError(
            f"{path} is a Motif model of an older `oni motif train`, without the dataset's"
            " quantiles; fit it again"
        )
    if not isinstance(saved, dict) or saved.get("format") != FORMAT:
        raise ValueError(f"{path} is not a Motif reward model (write one with `oni motif train`)")
    return MotifModel(
        state=saved["model"],
        stats=RunningMeanStd(**saved["stats"]),
        metrics=saved["metrics"],
        sources=saved["sources"],
    )


# -- the reward during RL -------------------------------------------------------------------------


class MotifReward(LabelTable):
    """The frozen model's r_int; LabelTable supplies the no-op hooks (no LLM during RL)."""

    name = "motif"

    def __init__(self, model_path: str | Path, nu_quantile: float = 0.5) -> None:
        """``nu_quantile``: the level of the dataset quantile of z to threshold at (Motif's
        ``--eps_threshold_quantile``), not a standard-normal one as for ranking."""
        super().__init__()
        self.model_path = str(model_path)
        saved = load_motif_model(Path(model_path))
        self.model = CharCNN()
        self.model.load_state_dict(saved.state)
        self.model.eval().requires_grad_(False)
        self.normalisation = saved.stats
        self.nu = saved.threshold(nu_quantile)
        self._last_sparsity = 0.0
        self._scores = ScoreCache()  # the model never changes: a caption is scored once

    def wants_annotation(self, caption: str) -> bool:
        return False

    def rewards(self, captions: list[str], occurrences: np.ndarray | None = None) -> np.ndarray:
        scores = self._scores.get(self.model, captions).double().numpy()
        r = ranking_reward(scores, self.normalisation, self.nu)
        self._last_sparsity = float((r > 0).mean()) if len(r) else 0.0
        return r

    def stats(self) -> dict[str, float]:
        return {**super().stats(), "oni_reward_sparsity": self._last_sparsity}

    def state_dict(self) -> dict[str, Any]:
        # The weights stay in the model file; the statistics identify which model a run used.
        return {"model_path": self.model_path, "normalisation": asdict(self.normalisation)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        # Resuming with another model would silently change the reward mid-run.
        if state["normalisation"] != asdict(self.normalisation):
            raise ValueError(
                f"this run was trained with the Motif model {state['model_path']}; "
                f"{self.model_path} has different normalisation statistics"
            )
