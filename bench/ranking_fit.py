"""What ONI-ranking's reward model learns from scripted pairs drawn as a run draws them, offline.

    OMP_NUM_THREADS=1 .venv/bin/python bench/ranking_fit.py --pairs 20000 200000 \
        --lr 1e-5 --updates 2000

A 500k-step reward-free ranking run (bench/learning.py) ended with its gate closed: was its model
unable to learn, or were there too few pairs to show it? This bench separates the two. Captions
are drawn by their counts in data/nethack_captions.tsv, 256 occurrences a learner batch, through
``ScriptedLabelSource`` (the run's sampler and rule: the caption matching its rule is
preferred, both or neither is a tie), then ``RankingReward`` trains on them as the feedback thread
would (batch 256, validation every 32 updates). Printed per setting, every ``--report-every``
updates: the distinct decided held-out pairs (the verdict needs 20), their loss (ln 2 = 0.693 is
chance) and accuracy, the verdict, and what the scores would pay: the share of the corpus's
helpful captions with z > 0 and the share of unhelpful occurrences with z > 0 (z normalised over
the corpus's occurrences, as the run's running statistics are over its experience, and paid as the
run pays: ``ranking_reward``).
"""

import argparse
import time
from collections import Counter

import numpy as np

from bench.corpus import corpus_counts
from trainer.labels import ScriptedLabelSource
from trainer.rewards.char_cnn import encode_captions
from trainer.rewards.normalisation import RunningMeanStd, ranking_reward
from trainer.rewards.ranking import RankingReward
from trainer.rewards.reward_model import score_captions

LEARNER_BATCH = 256  # the small preset's


def corpus() -> tuple[list[str], np.ndarray]:
    counts = corpus_counts()
    return list(counts), np.array(list(counts.values()), dtype=np.int64)


def scripted_pairs(
    captions: list[str], counts: np.ndarray, n: int, per_batch: int, seed: int
) -> list[tuple[str, str, int]]:
    """n pairs as a run's scripted source draws them, ``per_batch`` per learner batch."""
    rng = np.random.default_rng(seed)
    source = ScriptedLabelSource("pairs", pairs_per_offer=per_batch)
    pairs: list[tuple[str, str, int]] = []
    p = counts / counts.sum()
    while len(pairs) < n:
        drawn = rng.choice(len(captions), size=LEARNER_BATCH, p=p)
        source.offer(Counter(captions[i] for i in drawn))
        pairs += source.poll_pairs()
    return pairs[:n]


def what_it_pays(
    method: RankingReward, captions: list[str], counts: np.ndarray, helpful: np.ndarray
) -> tuple[float, float]:
    """(share of helpful captions paid, share of unhelpful occurrences paid), by the run's own
    reward with its statistics taken over the corpus's occurrences."""
    scores = score_captions(method.train_model, encode_captions(captions)).double().numpy()
    running = RunningMeanStd()
    running.update(scores, counts)
    paid = ranking_reward(scores, running, method.nu) > 0
    unhelpful = ~helpful
    paid_unhelpful = counts[paid & unhelpful].sum() / counts[unhelpful].sum()
    return float(paid[helpful].mean()), float(paid_unhelpful)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, nargs="+", default=[20_000, 200_000])
    parser.add_argument("--lr", type=float, nargs="+", default=[1e-5])
    parser.add_argument("--updates", type=int, default=2000)
    parser.add_argument("--report-every", type=int, default=500)
    parser.add_argument("--pairs-per-batch", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    captions, counts = corpus()
    rule = ScriptedLabelSource("pairs").label
    helpful = np.array([rule(c) > 0 for c in captions])
    print(
        f"corpus: {len(captions)} captions, {counts.sum()} occurrences, "
        f"{counts[helpful].sum() / counts.sum():.4%} of them helpful"
    )
    print(
        "| pairs | decided | lr | updates | held-out decided | held-out loss | accuracy | "
        "learned | helpful paid | unhelpful occ. paid | s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.pairs:
        pairs = scripted_pairs(captions, counts, n, args.pairs_per_batch, args.seed)
        decided = sum(p != 0 for *_, p in pairs)
        for lr in args.lr:
            method = RankingReward(lr=lr, background=False, seed=args.seed)
            method.add_pairs(pairs)
            start, done = time.perf_counter(), 0
            while done < args.updates:
                done += method.update(min(args.report_every, args.updates - done))
                stats = method.stats()
                paid_helpful, paid_unhelpful = what_it_pays(method, captions, counts, helpful)
                print(
                    f"| {n} | {decided} | {lr:g} | {done}"
                    f" | {stats.get('oni_rm_val_decided', 0):.0f}"
                    f" | {stats.get('oni_rm_val_loss', float('nan')):.3f}"
                    f" | {stats.get('oni_rm_val_accuracy', float('nan')):.2f}"
                    f" | {stats.get('oni_rm_learned', float('nan')):.0f}"
                    f" | {paid_helpful:.2f} | {paid_unhelpful:.3f}"
                    f" | {time.perf_counter() - start:.0f} |",
                    flush=True,
                )
            method.close()


if __name__ == "__main__":
    main()
