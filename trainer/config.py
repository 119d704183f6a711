"""The Sample Factory config of an `oni train` run: APPO as the paper ran it, the preset's scale,
ONI's own options, and the checks of what the command line's parser cannot see."""

import argparse
from typing import Any

from sample_factory.cfg.arguments import parse_full_cfg, parse_sf_args

from oni_core.presets import PRESETS, RNN_SIZES
from oni_core.run_layout import EXPERIMENT
from oni_core.tasks import TASKS
from trainer.annotator.options import (
    ANNOTATOR_OPTIONS,
    REPORTING_OPTIONS,
    load_prompt_file,
    read_api_key,
)
from trainer.methods import FEEDBACK, REWARD_OPTIONS, TASK_OPTIONS, applied_beta, prompt_kind
from trainer.options import add_sf_options, sf_values
from trainer.reporter.client import read_token
from trainer.sf_args import SfArgError, check_names, raise_instead_of_exit
from trainer.traces.options import TRACE_OPTIONS

ENV_NAME = "oni_nethack"
# APPO as the authors ran it: the paper's table 2, their configuration where the paper is silent
# (reference notes §3.1), each set explicitly even where Sample Factory 2's default agrees, so that
# a changed default cannot move a curve. docs/trainer.md lists every value with its source.
APPO_ARGS = {
    # Paper, table 2.
    "ppo_clip_ratio": 0.1,
    "ppo_clip_value": 1.0,
    "num_epochs": 1,
    "max_grad_norm": 4.0,
    "value_loss_coeff": 0.5,
    "exploration_loss": "entropy",
    # The authors' configuration (Sample Factory 1.120 as vendored by them).
    "with_vtrace": True,
    "vtrace_rho": 1.0,
    "vtrace_c": 1.0,
    "gamma": 0.99,
    "exploration_loss_coeff": 0.003,
    "normalize_returns": False,
    "optimizer": "adam",
    "adam_beta1": 0.9,
    "adam_beta2": 0.999,
    "adam_eps": 1e-6,
    "learning_rate": 1e-4,
    "lr_schedule": "constant",
    "rollout": 32,
    "recurrence": 32,  # V-trace needs recurrence == rollout
    "num_batches_per_epoch": 1,
    "max_policy_lag": 10_000,
    "worker_num_splits": 2,
    "kl_loss_coeff": 0.0,
    "use_rnn": True,
    "rnn_type": "gru",
    "rnn_num_layers": 1,
    "nonlinearity": "elu",
    "policy_initialization": "orthogonal",
    # The env reward is clipped to +-10 before ONI's ext_coeff scales it in the learner
    # (trainer/rewards/composite.py), as the authors' actor workers clipped it before theirs.
    "reward_scale": 1.0,
    "reward_clip": 10.0,
    # Sample Factory 2 options the authors' version did not have, at the value that keeps their
    # algorithm (docs/trainer.md says why for each).
    "value_bootstrap": False,
    "normalize_input": False,
    "shuffle_minibatches": False,
    "decoder_mlp_layers": [],
}
# Throughput-shaped settings per preset: the paper's scale on a GPU box, a tiny one on CPU.
SCALE_ARGS = {
    "cdgpt5": {"num_workers": 16, "num_envs_per_worker": 30, "batch_size": 4096},
    "small": {"num_workers": 2, "num_envs_per_worker": 4, "batch_size": 256},
}


ONI_OPTIONS = (
    *TASK_OPTIONS, *REWARD_OPTIONS, *ANNOTATOR_OPTIONS, *REPORTING_OPTIONS, *TRACE_OPTIONS
)  # fmt: skip


def add_oni_args(parser: argparse.ArgumentParser) -> None:
    oni = parser.add_argument_group("ONI")
    add_sf_options(oni, ONI_OPTIONS)
    oni.add_argument("--policy_preset", default="small", choices=sorted(PRESETS))


def build_cfg(args: argparse.Namespace) -> Any:
    """Sample Factory's full config for our CLI arguments and ``args.sf_args`` (Sample Factory's
    own flags, trainer/sf_args.py), all validated by its parser; SfArgError names a refused one."""
    scale = {**SCALE_ARGS[args.preset], **({"num_workers": args.workers} if args.workers else {})}
    task = TASKS[args.task]
    sf_args = {
        **APPO_ARGS,
        **scale,
        "rnn_size": RNN_SIZES[args.preset],
        "device": args.device,
        "algo": "APPO",
        "env": ENV_NAME,
        "experiment": EXPERIMENT,
        "train_dir": str(args.out),
        "train_for_env_steps": int(args.steps),
        "seed": args.seed,
        "save_every_sec": args.save_every_sec,
        "keep_checkpoints": 2,
        "restart_behavior": "resume",
        "experiment_summaries_interval": 10,
        "policy_preset": args.preset,
        **sf_values(args, ONI_OPTIONS),
        "oni_beta": applied_beta(args.beta, args.method, args.task, args.ext_coeff),
        "oni_ext_coeff": task.ext_coeff if args.ext_coeff is None else args.ext_coeff,
    }
    extra = list(getattr(args, "sf_args", None) or [])
    check_names(extra)
    ours = _sf_argv(sf_args)
    parser, _ = parse_sf_args(ours)  # it parses what it is given: the extra flags wait
    add_oni_args(parser)
    raise_instead_of_exit(parser)
    return parse_full_cfg(parser, [*ours, *extra])  # Sample Factory's own flags last: they win


def _sf_argv(sf_args: dict[str, Any]) -> list[str]:
    argv: list[str] = []
    for key, value in sf_args.items():
        # List options (nargs="*") take their items as separate tokens; [] is the bare flag.
        argv += [f"--{key}", *map(str, value)] if isinstance(value, list) else [f"--{key}={value}"]
    return argv


def check_args(args: argparse.Namespace) -> str | None:
    """What is wrong with the arguments that their parser cannot see, before anything starts."""
    for option in ONI_OPTIONS:
        if option.cli and (wrong := option.out_of_bounds(getattr(args, option.name))):
            return wrong
    if args.method == "motif":
        if args.motif_model is None:
            return "--method motif needs --motif-model MODEL.pt (write one with `oni motif train`)"
        if not args.motif_model.is_file():
            return f"--motif-model: no such file: {args.motif_model}"
    if args.report_url:
        if args.run_id is None or args.report_token_file is None:
            return "--report-url needs --run-id and --report-token-file"
        try:
            read_token(args.report_token_file)
        except (OSError, ValueError) as error:
            return f"--report-token-file: {error}"
    elif args.warm_start:
        return "--warm-start loads labels from the backend: it needs --report-url"
    if args.llm_api_key_file is not None:
        try:
            read_api_key(str(args.llm_api_key_file))
        except ValueError as error:
            return f"--llm-api-key-file: {error}"
    if args.prompt_file is not None:
        try:
            prompt = load_prompt_file(args.prompt_file)
        except ValueError as error:
            return f"--prompt-file: {error}"
        wanted = prompt_kind(args.method) if FEEDBACK[args.method] else None
        if wanted is not None and prompt.kind != wanted:
            return (
                f"--prompt-file: --method {args.method} needs a {wanted} prompt, not {prompt.kind}"
            )
    if getattr(args, "sf_args", None):
        try:
            build_cfg(args)
        except SfArgError as error:
            return str(error)
    return None
