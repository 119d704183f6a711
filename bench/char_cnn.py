"""The reward model's forward over the captions' bytes only vs the full-width stack.

    OMP_NUM_THREADS=1 .venv/bin/python bench/char_cnn.py --repeats 7

CharCNN.features runs each layer only where its window sees a caption byte (the rest is a
per-map constant); CharCNN.full_width_features is the plain stack over all 256 bytes. Timed, in
one process, interleaved (this machine is shared: read the ratios): scoring N captions the
agent sees for the first time (the learner's cache misses; drawn uniformly from the real
caption corpus's unique captions, so long rare ones weigh as they do among new captions), and
one training step of classification (256 captions) and of ranking (256 pairs, 512 captions
drawn by their corpus counts, as a run's pairs are).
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


def _scores(model: CharCNN, x: torch.Tensor, full: bool) -> torch.Tensor:
    features = model.full_width_features(x) if full else model.features(x)
    return model.head(features).squeeze(1)


def _score(model: CharCNN, x: torch.Tensor, full: bool) -> None:
    with torch.inference_mode():
        _scores(model, x, full)


def _step(model: CharCNN, optimizer: torch.optim.Optimizer, x: torch.Tensor, full: bool) -> None:
    loss = F.binary_cross_entropy_with_logits(_scores(model, x, full), torch.ones(len(x)))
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
    rng = np.random.default_rng(0)
    occurrences = np.array(list(counts.values()), dtype=np.float64)
    cases: dict[str, tuple[torch.Tensor, bool]] = {
        f"score {n} new captions": (
            encode_captions([unique[i] for i in rng.choice(len(unique), n, replace=False)]),
            False,
        )
        for n in (1, 5, 20, 50)
    }
    cases["train step, classification (256)"] = (
        encode_captions([unique[i] for i in rng.choice(len(unique), 256)]),
        True,
    )
    cases["train step, ranking (256 pairs)"] = (
        encode_captions(
            [unique[i] for i in rng.choice(len(unique), 512, p=occurrences / occurrences.sum())]
        ),
        True,
    )
    model = CharCNN()
    optimizer = torch.optim.SGD(model.parameters(), lr=0.0)  # the step's cost, weights kept
    timings: dict[tuple[str, bool], list[float]] = {}
    for _ in range(args.repeats):
        for name, (x, train) in cases.items():
            for full in (True, False):

                def call(x: torch.Tensor = x, train: bool = train, full: bool = full) -> None:
                    if train:
                        _step(model, optimizer, x, full)
                    else:
                        _score(model, x, full)

                timings.setdefault((name, full), []).append(_median_ms(call, args.calls))
    print("| case | longest caption (bytes) | full width ms | captions' bytes ms | ratio |")
    print("|---|---|---|---|---|")
    for name, (x, _) in cases.items():
        full = statistics.median(timings[name, True])
        prefix = statistics.median(timings[name, False])
        longest = int((x != 0).sum(1).max())
        print(f"| {name} | {longest} | {full:.2f} | {prefix:.2f} | {prefix / full:.2f} |")


if __name__ == "__main__":
    main()
