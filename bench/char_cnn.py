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
(``reward_model.distinct_rows``; the last column, against the captions' bytes column).
"""

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch
import torch.nn.functional as F

from bench.corpus import corpus_counts
from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.reward_model import distinct_rows


def _scores(model: CharCNN, x: torch.Tensor, full: bool) -> torch.Tensor:
    features = model.full_width_features(x) if full else model.features(x)
    return model.head(features).squeeze(1)


def _score(model: CharCNN, x: torch.Tensor, full: bool) -> None:
    with torch.inference_mode():
        _scores(model, x, full)


def _step(
    model: CharCNN,
    optimizer: torch.optim.Optimizer,
    store: torch.Tensor,
    rows: torch.Tensor,
    full: bool,
    distinct: bool,
) -> None:
    """One gradient step on the captions ``store[rows]``: every row scored, or each distinct."""
    if distinct:
        captions, inverse = distinct_rows(store, rows)
        scores = _scores(model, captions, full)[inverse]
    else:
        scores = _scores(model, store[rows], full)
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
    cases: dict[str, tuple[torch.Tensor, bool]] = {
        f"score {n} new captions": (
            torch.from_numpy(rng.choice(len(unique), n, replace=False)),
            False,
        )
        for n in (1, 5, 20, 50)
    }
    cases["train step, classification (256, mixed)"] = (
        torch.from_numpy(np.concatenate([
            rng.choice(len(unique), 128), rng.choice(len(unique), 128, p=by_count)
        ])),
        True,
    )  # fmt: skip
    cases["train step, ranking (256 pairs)"] = (
        torch.from_numpy(rng.choice(len(unique), 512, p=by_count)),
        True,
    )
    model = CharCNN()
    optimizer = torch.optim.SGD(model.parameters(), lr=0.0)  # the step's cost, weights kept
    forms = [(True, False), (False, False), (False, True)]  # (full width, distinct captions)
    timings: dict[tuple[str, bool, bool], list[float]] = {}
    for _ in range(args.repeats):
        for name, (rows, train) in cases.items():
            for full, distinct in forms if train else forms[:2]:

                def call(rows: torch.Tensor = rows, train: bool = train, full: bool = full,
                         distinct: bool = distinct) -> None:  # fmt: skip
                    if train:
                        _step(model, optimizer, store, rows, full, distinct)
                    else:
                        _score(model, store[rows], full)

                timings.setdefault((name, full, distinct), []).append(_median_ms(call, args.calls))
    print("| case | longest caption (bytes) | distinct captions | full width ms "
          "| captions' bytes ms | ratio | distinct captions ms | ratio |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for name, (rows, train) in cases.items():
        full_ms = statistics.median(timings[name, True, False])
        prefix_ms = statistics.median(timings[name, False, False])
        longest = int((store[rows] != 0).sum(1).max())
        once = ""
        if train:
            once_ms = statistics.median(timings[name, False, True])
            once = f"{once_ms:.2f} | {once_ms / prefix_ms:.2f}"
        print(f"| {name} | {longest} | {len(rows.unique())} | {full_ms:.2f} | {prefix_ms:.2f} "
              f"| {prefix_ms / full_ms:.2f} | {once or ' | '} |")  # fmt: skip


if __name__ == "__main__":
    main()
