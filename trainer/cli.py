"""The trainer's `oni` subcommands; heavy imports wait until a command runs."""

import argparse
from pathlib import Path
from typing import Any

from trainer.annotator.options import add_cli_options
from trainer.envs.tasks import TASKS
from trainer.methods import LABEL_SOURCES, METHODS
from trainer.policy.presets import PRESETS


def _train(args: argparse.Namespace) -> int:
    from trainer.train import train

    return train(args)


def add_train_parser(commands: Any) -> None:
    parser = commands.add_parser("train", help="train one APPO agent with an ONI reward")
    parser.add_argument("--task", default="score", choices=sorted(TASKS))
    parser.add_argument("--method", default="none", choices=sorted(METHODS))
    parser.add_argument("--beta", type=float, default=0.1, help="intrinsic reward coefficient")
    parser.add_argument(
        "--ext-coeff", type=float, default=None, help="extrinsic coefficient (task default)"
    )
    parser.add_argument("--steps", type=float, default=1e6, help="env steps to train for")
    parser.add_argument("--preset", default="small", choices=sorted(PRESETS))
    parser.add_argument("--workers", type=int, default=None, help="rollout worker processes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--label-source",
        default="llm",
        choices=["none", *LABEL_SOURCES],
        help="llm: the annotator and an LLM server; scripted: a fixed rule, for tests",
    )
    parser.add_argument("--max-episode-steps", type=int, default=None)
    parser.add_argument("--save-every-sec", type=int, default=120)
    parser.add_argument("--out", type=Path, required=True, help="run directory (resumes)")
    add_cli_options(parser)
    parser.set_defaults(func=_train)
