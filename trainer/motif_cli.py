"""`oni motif train`: fit the offline Motif reward model to LLM pair preferences before RL.

The pairs are annotator sinks (``labels.jsonl`` of earlier runs); the model file it writes is what
``oni train --method motif --motif-model FILE`` rewards with (trainer/rewards/motif.py). The
defaults are the Motif README's reward training: 10 epochs, batch 1024, Adam lr 1e-5, 80/20 split.
"""

import argparse
import sys
from pathlib import Path
from typing import Any


def _error(message: str) -> int:
    print(f"oni motif train: error: {message}", file=sys.stderr)
    return 2


def _motif_train(args: argparse.Namespace) -> int:
    # torch is imported here: `oni --help` and the other commands do without it.
    from trainer.rewards.motif import (
        load_pair_records,
        pair_sources,
        pairs_of,
        save_motif_model,
        split_sizes,
        total_steps,
        train_motif_model,
    )

    missing = [str(p) for p in args.pairs if not p.is_file()]
    if missing:
        return _error(f"--pairs: no such file: {', '.join(missing)}")
    try:
        records = load_pair_records(args.pairs)
    except ValueError as err:
        return _error(f"--pairs: {err}")
    if not records:
        return _error(f"--pairs: no ok pair records in {', '.join(map(str, args.pairs))}")
    pairs = pairs_of(records)
    ties = sum(p == 0 for *_, p in pairs)
    print(
        f"[motif] {len(pairs):,} pairs ({ties:,} ties) from {len(args.pairs)} file(s)", flush=True
    )

    n_train, _ = split_sizes(len(pairs), args.val_fraction)
    steps = total_steps(n_train, args.batch_size, args.epochs, args.steps)
    per_epoch = total_steps(n_train, args.batch_size, 1, None)

    def progress(step: int, loss: float, accuracy: float | None) -> None:
        shown = "-" if accuracy is None else f"{accuracy:.3f}"
        epoch = step / max(per_epoch, 1)
        print(
            f"[motif] step {step:,}/{steps:,} (epoch {epoch:.2f})  loss {loss:.4f}"
            f"  val_acc {shown}",
            flush=True,
        )

    try:
        state, stats, metrics = train_motif_model(
            pairs,
            epochs=args.epochs,
            steps=args.steps,
            lr=args.lr,
            batch_size=args.batch_size,
            seed=args.seed,
            val_fraction=args.val_fraction,
            eval_every=args.log_every,
            progress=progress,
        )
    except ValueError as err:
        return _error(str(err))
    save_motif_model(args.out, state, stats, metrics, pair_sources(records))
    accuracy = "-" if metrics.val_accuracy is None else f"{metrics.val_accuracy:.3f}"
    median = dict(metrics.quantiles)[0.5]
    print(
        f"[motif] wrote {args.out}: {metrics.train_pairs:,} train / {metrics.val_pairs:,} val"
        f" pairs, {metrics.captions:,} captions, val_acc {accuracy}, r over the training pairs:"
        f" mean {stats.mean:.4f} std {stats.std:.4f}, median z of their"
        f" {metrics.train_captions:,} captions {median:.4f}, {metrics.seconds:.1f} s",
        flush=True,
    )
    return 0


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value


def add_motif_parser(commands: Any) -> None:
    motif = commands.add_parser("motif", help="the offline Motif baseline").add_subparsers(
        dest="motif_command", required=True
    )
    train = motif.add_parser(
        "train",
        help="fit the Motif reward model to LLM pair preferences (before RL)",
        description=__doc__,
    )
    train.add_argument(
        "--pairs", type=Path, nargs="+", required=True, metavar="FILE",
        help="labels.jsonl files; their ok pair records are the dataset",
    )  # fmt: skip
    train.add_argument(
        "--out", type=Path, required=True, metavar="MODEL.pt", help="the model file to write"
    )
    train.add_argument(
        "--epochs",
        type=_positive,
        default=10,
        help="passes over the training pairs (default: Motif's %(default)s)",
    )
    train.add_argument(
        "--steps",
        type=_positive,
        default=None,
        help="gradient steps instead of --epochs (passes continue as needed; a short fit)",
    )
    train.add_argument(
        "--lr",
        type=float,
        default=1e-5,
        help="Adam learning rate (default: Motif's and the paper's %(default)s)",
    )
    train.add_argument(
        "--batch-size",
        type=_positive,
        default=1024,
        help="pairs per step (default: Motif's %(default)s)",
    )
    train.add_argument("--seed", type=int, default=0)
    train.add_argument(
        "--val-fraction", type=float, default=0.2,
        help="share of the pairs held out for validation (default %(default)s: Motif's 80/20)",
    )  # fmt: skip
    train.add_argument(
        "--log-every",
        type=_positive,
        default=None,
        help="steps between progress lines (default: one epoch)",
    )
    train.set_defaults(func=_motif_train)
