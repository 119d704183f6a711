"""The reward model's forward over the captions' bytes only vs the full-width stack.

    OMP_NUM_THREADS=1 .venv/bin/python bench/char_cnn.py --repeats 7

CharCNN.features runs each layer only where its window sees a caption byte (the rest is a
per-map constant); CharCNN.full_width_features is the plain stack over all 256 bytes. Timed, in
one process, interleaved (this machine is shared: read the ratios): scoring N captions the
agent sees for the first time (the learner's cache misses; drawn uniformly from the real
caption corpus's unique captions, so long rare ones weigh as they do among new captions), and
one training step of classification (256 captions, half uniformly over the unique captions and
half by their corpus counts: the default mixed sampling) and of ranking (256 pairs, 512 captions
drawn by their corpus counts, as a run's pairs are). A training step is also timed as the
reward models take it, each distinct caption of the batch scored once
(``reward_model.distinct_rows``; against the captions' bytes column), and as they take it on the
CPU (the last column, against the distinct captions' one): the reward model's own ``_gradient``,
its convolutions in chunks of ``TRAIN_CHUNK`` captions and its head once.
"""

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch
import torch.nn.functional as F

from bench.corpus import corpus_counts
from trainer.rewards import reward_model
from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.classification import ClassificationReward
from trainer.rewards.ranking import RankingReward
from trainer.rewards.reward_model import OnlineRewardModel, distinct_rows


def _scores(model: CharCNN, x: torch.Tensor, full: bool) -> torch.Tensor:
    features = model.full_width_features(x) if full else model.features(x)
    return model.head_scores(features)


def _score(model: CharCNN, x: torch.Tensor, full: bool) -> None:
    with torch.inference_mode():
        _scores(model, x, full)


def _step(
    model: CharCNN,
    optimizer: torch.optim.Optimizer,
    store: torch.Tensor,
    rows: torch.Tensor,
    how: str,
    method: OnlineRewardModel,
) -> None:
    """One gradient step on the captions ``store[rows]``, ``how``: every row scored (over the
    full width or the captions' bytes), each distinct caption once, or by ``method``'s own
    ``_gradient`` (rows of pairs as ranking draws them)."""
    if how == "chunks":
        captions, inverse = distinct_rows(store, rows)
        index = inverse.reshape(-1, 2) if isinstance(method, RankingReward) else inverse
        method._gradient(model, captions, index, torch.ones(len(index)))
    else:
        if how == "distinct":
            captions, inverse = distinct_rows(store, rows)
            scores = _scores(model, captions, full=False)[inverse]
        else:
            scores = _scores(model, store[rows], full=how == "full")
        loss = F.binary_cross_entropy_with_logits(scores, torch.ones(len(rows)))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
    optimizer.step()


def _median_ms(fn: Callable[[], None], calls: int) -> float:
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="interleaved rounds")
    parser.add_argument("--calls", type=int, default=20, help="timed calls per round")
    args = parser.parse_args()
    torch.set_num_threads(1)
    counts = corpus_counts()
    unique = list(counts)
    store = encode_captions(unique)
    rng = np.random.default_rng(0)
    by_count = np.array(list(counts.values()), dtype=np.float64)
    by_count /= by_count.sum()
    # Each case's rows, and for a training step the reward model whose own step it times.
    cases: dict[str, tuple[torch.Tensor, OnlineRewardModel | None]] = {
        f"score {n} new captions": (
            torch.from_numpy(rng.choice(len(unique), n, replace=False)),
            None,
        )
        for n in (1, 5, 20, 50)
    }
    cases["train step, classification (256, mixed)"] = (
        torch.from_numpy(np.concatenate([
            rng.choice(len(unique), 128), rng.choice(len(unique), 128, p=by_count)
        ])),
        ClassificationReward(background=False),
    )  # fmt: skip
    cases["train step, ranking (256 pairs)"] = (
        torch.from_numpy(rng.choice(len(unique), 512, p=by_count)),
        RankingReward(background=False),
    )
    model = CharCNN()
    optimizer = torch.optim.SGD(model.parameters(), lr=0.0)  # the step's cost, weights kept
    forms = ["full", "bytes", "distinct", "chunks"]
    timings: dict[tuple[str, str], list[float]] = {}
    for _ in range(args.repeats):
        for name, (rows, method) in cases.items():
            for how in forms if method else forms[:2]:

                def call(rows: torch.Tensor = rows, method: OnlineRewardModel | None = method,
                         how: str = how) -> None:  # fmt: skip
                    if method:
                        _step(model, optimizer, store, rows, how, method)
                    else:
                        _score(model, store[rows], full=how == "full")

                timings.setdefault((name, how), []).append(_median_ms(call, args.calls))
    print(f"| case | longest caption (bytes) | distinct captions | full width ms "
          f"| captions' bytes ms | ratio | distinct captions ms | ratio "
          f"| chunks of {reward_model.TRAIN_CHUNK} ms | ratio |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, (rows, method) in cases.items():
        ms = {how: statistics.median(t) for (case, how), t in timings.items() if case == name}
        longest = int((store[rows] != 0).sum(1).max())
        steps = " | | | "
        if method:
            steps = (f"{ms['distinct']:.2f} | {ms['distinct'] / ms['bytes']:.2f} "
                     f"| {ms['chunks']:.2f} | {ms['chunks'] / ms['distinct']:.2f}")  # fmt: skip
        print(f"| {name} | {longest} | {len(rows.unique())} | {ms['full']:.2f} "
              f"| {ms['bytes']:.2f} | {ms['bytes'] / ms['full']:.2f} | {steps} |")  # fmt: skip
        if method:
            method.close()


if __name__ == "__main__":
    main()
