"""The trainer's `oni` subcommands; heavy imports wait until a command runs."""

import argparse
from pathlib import Path
from typing import Any

from oni_core.presets import PRESETS
from trainer.annotator.options import ANNOTATOR_OPTIONS, REPORTING_OPTIONS
from trainer.methods import REWARD_OPTIONS, TASK_OPTIONS
from trainer.options import DefaultsHelpFormatter, add_cli_options
from trainer.traces.options import TRACE_OPTIONS


def _train(args: argparse.Namespace) -> int:
    from trainer.train import train

    return train(args)


def _eval(args: argparse.Namespace) -> int:
    from trainer.traces.evaluate import evaluate

    return evaluate(args)


def add_train_parser(commands: Any) -> None:
    parser = commands.add_parser(
        "train", help="train one APPO agent with an ONI reward",
        formatter_class=DefaultsHelpFormatter,
        epilog="Sample Factory's own flags pass through to its parser, e.g. --gamma 0.995 "
        "--with_wandb True --wandb_project oni (all but those oni train sets itself).",
    )  # fmt: skip
    parser.add_argument("--steps", type=float, default=1e6, help="env steps to train for")
    parser.add_argument("--preset", default="small", choices=sorted(PRESETS))
    parser.add_argument("--workers", type=int, default=None, help="rollout worker processes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--device", default="cpu", choices=["cpu", "gpu"], help="where the policy trains"
    )
    parser.add_argument("--save-every-sec", type=int, default=120)
    parser.add_argument("--out", type=Path, required=True, help="run directory (resumes)")
    add_cli_options(parser, "task", TASK_OPTIONS)
    add_cli_options(parser, "reward methods", REWARD_OPTIONS)
    add_cli_options(parser, "annotator (label source llm)", ANNOTATOR_OPTIONS)
    add_cli_options(parser, "episode traces (the run page's viewer)", TRACE_OPTIONS)
    add_cli_options(
        parser, "reporting to the ONI Lab backend (off without --report-url)", REPORTING_OPTIONS
    )
    parser.set_defaults(func=_train)


def add_eval_parser(commands: Any) -> None:
    parser = commands.add_parser(
        "eval", help="play a trained policy and record its episodes (no training)",
        formatter_class=DefaultsHelpFormatter,
    )  # fmt: skip
    parser.add_argument("--run", type=Path, required=True, help="the run directory (--out)")
    parser.add_argument("--checkpoint", type=Path, default=None,
                        help="a checkpoint_*.pth (default: the run's latest)")  # fmt: skip
    parser.add_argument("--episodes", type=int, default=1, help="episodes to play")
    parser.add_argument("--task", default=None, help="NetHack task (default: the run's)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the games")
    parser.add_argument("--max-episode-steps", type=int, default=None,
                        help="end episodes after this many steps (default: the run's)")  # fmt: skip
    parser.add_argument("--deterministic", action="store_true",
                        help="take the most likely action instead of sampling")  # fmt: skip
    parser.add_argument("--ttyrec", action="store_true",
                        help="also write NLE ttyrecs under traces/ttyrec/")  # fmt: skip
    parser.set_defaults(func=_eval)
