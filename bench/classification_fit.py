"""What ONI-classification's model learns of the blank message from scripted labels, offline.

    OMP_NUM_THREADS=1 .venv/bin/python bench/classification_fit.py --updates 1000 --report-every 250

Reward-free classification runs (bench/learning.py, 1.5M steps) paid the blank message on ~23%
of their steps, though their training sets held it labelled 0. This bench separates the model
from the run. Every caption of data/nethack_captions.tsv is labelled by ``ScriptedLabelSource``'s
rule and ``ClassificationReward`` trains on them as the feedback thread would (batch 256, the
held-out split of ``is_held_out``), in each of its ways of drawing a training batch
(the trainer's ``--class-sampling``; the corpus's frequencies stand in for the experience's):

* ``captions``: uniformly over the labelled captions, one row each (the authors' shuffled
  DataLoader over their classifier dataset, and the default): the blank is 1 row in ~3,000;
* ``occurrences``: each row with the probability of its caption's occurrences (the natural
  distribution that the paper's ranking ablation keeps): the blank, 21% of the corpus's
  occurrences, is about a quarter of a batch (the held-out tenth is drawn from neither);
* ``mixed``: half of each batch by occurrence, half uniformly over captions.

Printed every ``--report-every`` updates: P(y=1 | blank), the share of helpful captions paid
(recall), the share of the unhelpful non-blank occurrences paid, and the blank's share of all
paid occurrences (what a run's r_int would mostly be).
"""

import argparse
import time

import numpy as np
import torch

from bench.corpus import corpus_counts
from trainer.labels import ScriptedLabelSource
from trainer.rewards.char_cnn import encode_captions
from trainer.rewards.classification import ClassificationReward
from trainer.rewards.reward_model import score_captions
from trainer.rewards.sampling import SAMPLINGS


def what_it_pays(
    method: ClassificationReward, captions: list[str], counts: np.ndarray, helpful: np.ndarray
) -> tuple[float, float, float, float]:
    """(P(y=1 | blank), helpful captions paid, unhelpful non-blank occurrences paid, the blank's
    share of paid occurrences), by the method's own reward (1[P > eta])."""
    logits = score_captions(method.train_model, encode_captions(captions))
    p = torch.sigmoid(logits).numpy()
    paid = p > method.eta
    blank = np.array([c == "" for c in captions])
    rest = ~helpful & ~blank
    paid_occurrences = counts[paid].sum()
    blank_share = counts[paid & blank].sum() / paid_occurrences if paid_occurrences else 0.0
    return (
        float(p[blank][0]),
        float(paid[helpful].mean()),
        float(counts[paid & rest].sum() / counts[rest].sum()),
        float(blank_share),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sampling", nargs="+", default=list(SAMPLINGS), choices=list(SAMPLINGS))
    parser.add_argument("--updates", type=int, default=3000)
    parser.add_argument("--report-every", type=int, default=500)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    args = parser.parse_args()

    by_caption = corpus_counts()
    captions = list(by_caption)
    counts = np.array(list(by_caption.values()), dtype=np.int64)
    rule = ScriptedLabelSource("labels").label
    labels = {c: rule(c) for c in captions}
    helpful = np.array([labels[c] > 0 for c in captions])
    print(f"corpus: {len(captions)} captions, {counts.sum()} occurrences; helpful: "
          f"{helpful.sum()} captions, {counts[helpful].sum() / counts.sum():.3%} of occurrences; "
          f"blank: {by_caption[''] / counts.sum():.1%} of occurrences")  # fmt: skip
    print(
        "| sampling | seed | updates | P(helpful \\| blank) | helpful paid | unhelpful occ. "
        "paid (blank aside) | blank's share of paid occ. | held-out bal. acc. | s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for sampling in args.sampling:
        for seed in args.seeds:
            method = ClassificationReward(background=False, seed=seed, sampling=sampling)
            method.rewards(captions, counts)  # the experience, as the learner's batches tell it
            method.add_labels(labels)
            start, done = time.perf_counter(), 0
            while done < args.updates:
                done += method.update(min(args.report_every, args.updates - done))
                p_blank, recall, rest, blank_share = what_it_pays(method, captions, counts, helpful)
                balanced = method.stats().get("oni_rm_val_balanced_accuracy", float("nan"))
                print(f"| {sampling} | {seed} | {done} | {p_blank:.3f} | {recall:.2f} | "
                      f"{rest:.4f} | {blank_share:.0%} | {balanced:.2f} | "
                      f"{time.perf_counter() - start:.0f} |", flush=True)  # fmt: skip
            method.close()


if __name__ == "__main__":
    main()
