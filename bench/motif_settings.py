"""Offline Motif's reward training under two settings, on scripted pairs of the caption corpus.

    OMP_NUM_THREADS=1 .venv/bin/python bench/motif_settings.py --pairs 20000 \
        --setting 10,1024,1e-5 --setting 5,1024,1e-4

A setting is epochs,batch,lr: ``10,1024,1e-5`` is the Motif README's ``train_reward.py`` command
(``oni motif train``'s default), ``5,1024,1e-4`` its script's own defaults. Both captions of a pair
are drawn uniformly from the corpus's distinct captions (drawn by their counts almost every pair is
"It's a wall." against itself, a tie) and labelled by ``trainer.labels.ScriptedLabelSource``'s
rule: the caption matching it is preferred, both or neither is a tie. Printed per
setting: held-out accuracy on decided pairs (Motif's validation), loss, steps, seconds, and what
rounding the quantiles to two decimals (Motif's ``train_norm_quantiles.csv``) does to nu at 0.5.
"""

import argparse
import json

import numpy as np
import torch

from bench.corpus import corpus_captions
from trainer.labels import ScriptedLabelSource
from trainer.rewards.char_cnn import CharCNN, encode_captions
from trainer.rewards.motif import split_pairs, train_motif_model
from trainer.rewards.reward_model import score_captions


def scripted_pairs(n: int, seed: int) -> list[tuple[str, str, int]]:
    captions = corpus_captions()
    rule = ScriptedLabelSource("pairs").label
    rng = np.random.default_rng(seed)
    pairs = []
    for i, j in rng.integers(len(captions), size=(n, 2)):
        a, b = captions[i], captions[j]
        la, lb = rule(a), rule(b)
        pairs.append((a, b, 0 if la == lb else 1 if la > lb else 2))
    return pairs


def rounding_effect(pairs, state, stats, metrics, seed: int) -> dict[str, float]:
    """nu at 0.5, exact and rounded to 2 decimals, and the share of the unique training captions
    (and of the training pairs' caption occurrences) whose reward the rounding turns on or off."""
    model = CharCNN()
    model.load_state_dict(state)
    model.eval()
    train, _ = split_pairs(len(pairs), 0.2, seed)
    occurrences = [c for i in train.tolist() for c in pairs[i][:2]]
    unique = list(dict.fromkeys(occurrences))
    z = {
        c: (float(r) - stats.mean) / stats.std
        for c, r in zip(unique, score_captions(model, encode_captions(unique)), strict=True)
    }
    nu = dict(metrics.quantiles)[0.5]
    rounded = round(nu, 2)
    low, high = min(nu, rounded), max(nu, rounded)
    switched = {c for c, v in z.items() if low < v <= high}
    return {
        "nu_0.5": nu,
        "nu_0.5_rounded": rounded,
        "unique_switched": len(switched) / len(unique),
        "occurrences_switched": sum(c in switched for c in occurrences) / len(occurrences),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--setting", action="append", required=True, help="epochs,batch,lr")
    args = parser.parse_args()
    torch.set_num_threads(1)
    pairs = scripted_pairs(args.pairs, args.seed)
    decided = sum(p != 0 for *_, p in pairs)
    print(json.dumps({"pairs": len(pairs), "decided": decided}), flush=True)
    for setting in args.setting:
        epochs, batch, lr = setting.split(",")
        state, stats, metrics = train_motif_model(
            pairs, epochs=int(epochs), batch_size=int(batch), lr=float(lr), seed=args.seed
        )
        row = {
            "setting": setting,
            "steps": metrics.steps,
            "val_accuracy": metrics.val_accuracy,
            "val_loss": metrics.val_loss,
            "train_loss": metrics.train_loss,
            "seconds": round(metrics.seconds, 1),
            **rounding_effect(pairs, state, stats, metrics, args.seed),
        }
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
