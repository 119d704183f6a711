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
    parser.add_argument(
        "--beta", type=float, default=None, help="intrinsic reward coefficient (paper's default)"
    )
    parser.add_argument(
        "--ext-coeff", type=float, default=None, help="extrinsic coefficient (task default)"
    )
    parser.add_argument("--steps", type=float, default=1e6, help="env steps to train for")
    parser.add_argument("--preset", default="small", choices=sorted(PRESETS))
    parser.add_argument("--workers", type=int, default=None, help="rollout worker processes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--device", default="cpu", choices=["cpu", "gpu"], help="where the policy trains"
    )
    parser.add_argument(
        "--label-source",
        default="llm",
        choices=["none", *LABEL_SOURCES],
        help="llm: the annotator and an LLM server; scripted: a fixed rule, for tests",
    )
    parser.add_argument("--max-episode-steps", type=int, default=None)
    parser.add_argument("--save-every-sec", type=int, default=120)
    parser.add_argument("--out", type=Path, required=True, help="run directory (resumes)")
    methods = parser.add_argument_group("reward methods")
    methods.add_argument("--eta", type=float, default=0.5, help="classification threshold")
    methods.add_argument(
        "--no-threshold", dest="threshold", action="store_false",
        help="classification: reward P(y=1|c) itself instead of 1[P > eta]",
    )  # fmt: skip
    methods.add_argument(
        "--nu-quantile", type=float, default=0.5,
        help="ranking, motif: reward z above this standard-normal quantile (0.5: nu = 0)",
    )  # fmt: skip
    methods.add_argument(
        "--motif-model", type=Path, default=None, metavar="MODEL.pt",
        help="motif: the reward model written by `oni motif train` (required for --method motif)",
    )  # fmt: skip
    methods.add_argument(
        "--continuous-after", type=int, default=25_000,
        help="labels after which the reward model trains in the learner thread (paper §3.1)",
    )  # fmt: skip
    methods.add_argument(
        "--rm-cpu-share", type=float, default=1.0,
        help="most of one core the reward-model feedback thread may use (1: the paper's cadence)",
    )  # fmt: skip
    methods.add_argument(
        "--label-subsample", type=float, default=1.0,
        help="fraction of LLM labels kept (the paper's 0.1 / 0.01 ablation)",
    )  # fmt: skip
    add_cli_options(parser)
    backend = parser.add_argument_group(
        "reporting to the ONI Lab backend (off without --report-url)"
    )
    backend.add_argument(
        "--report-url", default=None, metavar="URL",
        help="backend base URL, e.g. http://127.0.0.1:8000: ship metrics, labels and events there",
    )  # fmt: skip
    backend.add_argument("--run-id", type=int, default=None, help="the run's id in the backend")
    backend.add_argument(
        "--report-token-file", type=Path, default=None, metavar="PATH",
        help="file holding the run's token (never on the command line or in the environment)",
    )  # fmt: skip
    backend.add_argument(
        "--prompt-file", type=Path, default=None, metavar="PATH",
        help='the run\'s pinned prompt version: JSON {"id", "goal", "kind", "system_prompt", '
        '"template"} (default: the shipped prompt of --llm-goal)',
    )  # fmt: skip
    backend.add_argument(
        "--warm-start", action="store_true",
        help="first load every SQL label of the prompt version and model (off: the paper's setup)",
    )  # fmt: skip
    parser.set_defaults(func=_train)
