"""Offline Motif (Klissarov-Doro et al. 2023; ONI paper §3.2, eq. motif_thresholding): the baseline
whose reward model is fitted before RL to a fixed dataset D of LLM pair preferences, then frozen.

    P(a > b) = sigmoid(r(a) - r(b))          r: the char-CNN, fitted as ONI-ranking fits it
    z(c) = (r(c) - mu_D) / sigma_D           mu_D, sigma_D: mean and std of r over D's captions
    r_int(c) = 1[z(c) > nu] * z(c)           nu = Phi^-1(nu_quantile); 0.5 gives nu = 0

The model, loss and reward equation are ONI-ranking's (ranking.py, reward_model.py); what differs
is when the model learns (``oni motif train``, before RL) and where mu and sigma come from: the
dataset, every occurrence of a caption in D counting (Motif's reward_mean / reward_var are likewise
over all training pair rewards, so frequency-weighted), saved with the model and never updated.

nu: Motif thresholds at an empirical quantile of the normalised rewards of D's unique messages; we
use the standard-normal quantile of ONI-ranking (the paper's replacement), so ``--nu-quantile``
means the same for both methods and the default nu = 0 thresholds at the dataset mean.

Training draws batches uniformly with replacement (as online) from a random (1 - val_fraction)
share of the pairs, Motif's random 80/20 split by default; validation reports the loss and the
accuracy on decided pairs (ties skipped) of the other share.
"""

import json
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from pydantic import ValidationError

from backend.schemas.annotations import PairLabelRecord
from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.ranking import (
    PREFERENCE_TARGET,
    RunningMeanStd,
    bradley_terry_logits,
    ranking_reward,
)
from trainer.rewards.reward_model import ScoreCache, held_out_metrics, score_captions
from trainer.rewards.table import LabelTable

FORMAT = "oni-motif-1"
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
    """(caption_a, caption_b, preference 0 tie / 1 a / 2 b) of each record."""
    return [(r.caption_a, r.caption_b, r.preference) for r in records]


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
    steps: int
    train_loss: float  # mean over the steps since the last validation
    val_loss: float | None  # None without held-out pairs
    val_accuracy: float | None  # also None when every held-out pair is a tie
    seconds: float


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


def train_motif_model(
    pairs: list[Pair],
    *,
    steps: int = 2000,
    lr: float = 1e-5,
    batch_size: int = 256,
    seed: int = 0,
    val_fraction: float = 0.2,
    eval_every: int = 100,
    progress: Progress | None = None,
) -> tuple[dict[str, torch.Tensor], RunningMeanStd, MotifMetrics]:
    """Fit the Bradley-Terry char-CNN to ``pairs``; returns (weights, D's statistics of r, metrics).

    ``progress`` is called every ``eval_every`` steps and after the last one.
    """
    if not 0 <= val_fraction < 1:
        raise ValueError(f"val_fraction must be in [0, 1), not {val_fraction}")
    started = time.monotonic()
    captions = list(dict.fromkeys(c for a, b, _ in pairs for c in (a, b)))
    row = {c: i for i, c in enumerate(captions)}
    x = encode_captions(captions)
    index = torch.tensor([(row[a], row[b]) for a, b, _ in pairs], dtype=torch.int64).reshape(-1, 2)
    targets = torch.tensor([PREFERENCE_TARGET[p] for *_, p in pairs], dtype=torch.float32)

    rng = torch.Generator().manual_seed(seed)
    order = torch.randperm(len(pairs), generator=rng)
    n_val = int(len(pairs) * val_fraction)
    val, train = order[:n_val], order[n_val:]
    if len(train) == 0:
        raise ValueError(f"no training pairs among {len(pairs)} (val_fraction {val_fraction})")
    progress_val = val[:PROGRESS_VAL_PAIRS]

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = CharCNN()
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    losses: list[float] = []
    train_loss = float("nan")
    for step in range(1, steps + 1):
        drawn = train[torch.randint(len(train), (min(batch_size, len(train)),), generator=rng)]
        a, b = index[drawn].unbind(1)
        loss = F.binary_cross_entropy_with_logits(
            bradley_terry_logits(model, x[a], x[b]), targets[drawn]
        )
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
        if step % eval_every == 0 or step == steps:
            train_loss = float(np.mean(losses))
            losses.clear()
            if progress is not None:
                _, accuracy = _evaluate(model, x, index[progress_val], targets[progress_val])
                progress(step, train_loss, accuracy)

    val_loss, val_accuracy = _evaluate(model, x, index[val], targets[val])
    model.eval()
    counts = np.bincount(index.ravel().numpy(), minlength=len(captions))
    stats = RunningMeanStd()
    stats.update(np.repeat(score_captions(model, x).double().numpy(), counts))
    metrics = MotifMetrics(
        pairs=len(pairs),
        captions=len(captions),
        train_pairs=len(train),
        val_pairs=len(val),
        steps=steps,
        train_loss=train_loss,
        val_loss=val_loss,
        val_accuracy=val_accuracy,
        seconds=time.monotonic() - started,
    )
    return model.state_dict(), stats, metrics


# -- the saved model ------------------------------------------------------------------------------


@dataclass
class MotifModel:
    state: dict[str, torch.Tensor]
    stats: RunningMeanStd
    metrics: dict[str, Any]
    sources: dict[str, list[str]]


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
        super().__init__()
        self.model_path = str(model_path)
        saved = load_motif_model(Path(model_path))
        self.model = CharCNN()
        self.model.load_state_dict(saved.state)
        self.model.eval().requires_grad_(False)
        self.normalisation = saved.stats
        self.nu = NormalDist().inv_cdf(nu_quantile)
        self._last_sparsity = 0.0
        self._scores = ScoreCache()  # the model never changes: a caption is scored once

    def wants_annotation(self, caption: str) -> bool:
        return False

    def rewards(self, captions: list[str]) -> np.ndarray:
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
