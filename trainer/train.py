"""`oni train`: one APPO run on a NetHack task with an ONI reward, standalone (no backend).

All Sample Factory settings ONI uses are chosen here, per policy preset; everything under
``--out`` belongs to the run: Sample Factory's checkpoints and TensorBoard summaries,
``metrics.jsonl``, ``labels.jsonl``, ``captions.jsonl`` (caption counts), ``events.jsonl`` and
``config.json``. Starting again on the same ``--out`` resumes. With ``--report-url`` a reporter
thread ships those records to the backend as well (trainer/reporter/, docs/reporting.md).
"""

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import psutil
from sample_factory.algo.runners.runner import AlgoObserver, Runner
from sample_factory.algo.utils.context import global_model_factory
from sample_factory.algo.utils.misc import EPISODIC, TRAIN_STATS, ExperimentStatus
from sample_factory.cfg.arguments import parse_full_cfg, parse_sf_args
from sample_factory.envs.env_utils import register_env
from sample_factory.train import make_runner

from trainer import learner_hook
from trainer.annotator.options import (
    ANNOTATOR_OPTIONS,
    REPORTING_OPTIONS,
    load_prompt_file,
    read_api_key,
)
from trainer.envs.tasks import TASKS
from trainer.methods import FEEDBACK, REWARD_OPTIONS, TASK_OPTIONS, applied_beta
from trainer.options import add_sf_options, sf_values
from trainer.policy.cdgpt5 import make_nethack_encoder
from trainer.policy.presets import PRESETS, RNN_SIZES
from trainer.reporter.client import BackendLink, read_token
from trainer.reporter.events import append_event
from trainer.reporter.reporter import Reporter
from trainer.sf_args import SfArgError, check_names, raise_instead_of_exit
from trainer.sf_env import make_sf_env

ENV_NAME = "oni_nethack"
EXPERIMENT = "run"
# How long a finished trainer keeps trying to deliver its last records (then `oni report` can).
REPORTER_CLOSE_TIMEOUT_S = 30.0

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


ONI_OPTIONS = (*TASK_OPTIONS, *REWARD_OPTIONS, *ANNOTATOR_OPTIONS, *REPORTING_OPTIONS)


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


def register_components() -> None:
    register_env(ENV_NAME, make_sf_env)
    global_model_factory().register_encoder_factory(make_nethack_encoder)
    learner_hook.install()


class MetricsRecorder(AlgoObserver):
    """Writes episode and training stats to metrics.jsonl and prints a progress line.

    Training records carry the learner's scalars (losses and ONI's ``oni_*`` reward statistics) at
    most once per ``train_every_s``: every batch would be thousands of lines per run.
    """

    def __init__(
        self, out: Path, total_steps: int, every_s: float = 10.0, train_every_s: float = 2.0
    ) -> None:
        self.path = out / "metrics.jsonl"
        self.total_steps = total_steps
        self.every_s = every_s
        self.train_every_s = train_every_s
        self.last_train_record = -float("inf")
        self.pending_train: dict[str, Any] | None = None  # the newest, until written
        self.last_written_train: tuple[int, float] | None = None  # (env_step, wall_time)
        self.started = time.monotonic()
        self.last_print = 0.0
        self.start_steps: int | None = None

    def on_episode(self, runner: Runner, msg: dict, policy_id: int) -> None:
        record = {
            "kind": "episode",
            "env_step": runner.env_steps.get(policy_id, 0),
            "wall_time": time.time(),
            **{k: _scalar(v) for k, v in msg[EPISODIC].items() if k != "episode_extra_stats"},
            **{k: _scalar(v) for k, v in msg[EPISODIC].get("episode_extra_stats", {}).items()},
        }
        self._append(record)

    def on_train_stats(self, runner: Runner, msg: dict, policy_id: int) -> None:
        stats = {k: _scalar(v) for k, v in msg[TRAIN_STATS].items()}
        self.pending_train = {
            "kind": "train",
            "env_step": runner.env_steps.get(policy_id, 0),
            "wall_time": time.time(),
            **{k: v for k, v in stats.items() if isinstance(v, int | float)},
        }
        now = time.monotonic()
        if now - self.last_train_record >= self.train_every_s:
            self.last_train_record = now
            self._flush_train()

    def _flush_train(self) -> None:
        if self.pending_train is None:
            return
        record, self.pending_train = self.pending_train, None
        point = (record["env_step"], record["wall_time"])
        if self.last_written_train is not None:
            steps, seconds = (a - b for a, b in zip(point, self.last_written_train, strict=True))
            if seconds > 0:
                record["fps"] = steps / seconds  # since the previous train record
        self.last_written_train = point
        self._append(record)

    def _append(self, record: dict[str, Any]) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps(record) + "\n")

    def on_training_step(self, runner: Runner, training_iteration_since_resume: int) -> None:
        steps = sum(runner.env_steps.values())
        now = time.monotonic()
        if self.start_steps is None:
            self.start_steps = steps
        if now - self.last_print < self.every_s:
            return
        self.last_print = now
        fps = (steps - self.start_steps) / max(now - self.started, 1e-6)
        eta = (self.total_steps - steps) / fps if fps > 0 else float("inf")
        print(
            f"[oni] steps {steps:,}/{self.total_steps:,} ({100 * steps / self.total_steps:.1f}%)"
            f"  fps {fps:,.0f}  eta {_duration(eta)}",
            flush=True,
        )

    def on_stop(self, runner: Runner) -> None:
        self._flush_train()
        steps = sum(runner.env_steps.values())
        elapsed = time.monotonic() - self.started
        record = {
            "kind": "summary",
            "env_step": steps,
            "wall_time": time.time(),
            "steps_this_session": steps - (self.start_steps or 0),
            "seconds": elapsed,
            "fps": (steps - (self.start_steps or 0)) / max(elapsed, 1e-6),
        }
        self._append(record)


def _scalar(value: Any) -> Any:
    return value.item() if hasattr(value, "item") else value


def _duration(seconds: float) -> str:
    if seconds == float("inf"):
        return "?"
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m{secs:02d}s" if hours else f"{minutes}m{secs:02d}s"


class WorkerWatchdog(threading.Thread, AlgoObserver):
    """Sample Factory waits forever when a worker process dies; this makes the trainer exit 1.

    Armed once the workers are up (``on_start``); disarmed when the runner itself begins stopping
    (``on_stop``), since then the workers exit on purpose.
    """

    def __init__(self, poll_s: float = 1.0) -> None:
        super().__init__(name="oni-watchdog", daemon=True)
        self.poll_s = poll_s
        self.stopping = threading.Event()

    def on_start(self, runner: Runner) -> None:
        self.start()

    def on_stop(self, runner: Runner) -> None:
        self.stopping.set()

    def run(self) -> None:
        me = psutil.Process()
        watched: dict[int, psutil.Process] = {}
        while not self.stopping.wait(self.poll_s):
            for child in me.children(recursive=False):
                watched.setdefault(child.pid, child)
            for pid, child in list(watched.items()):
                if self.stopping.is_set():
                    return
                try:
                    dead = child.status() == psutil.STATUS_ZOMBIE
                except psutil.NoSuchProcess:
                    dead = True
                if dead:
                    print(
                        f"[oni] error: worker process {pid} died; stopping the run "
                        "(Sample Factory would wait for it forever)",
                        file=sys.stderr,
                        flush=True,
                    )
                    for other in me.children(recursive=True):
                        other.kill()
                    os._exit(1)


def _check_args(args: argparse.Namespace) -> str | None:
    """What is wrong with the arguments that their parser cannot see, before anything starts."""
    if args.llm_pairs_per_batch < 1:
        return f"--pairs-per-batch must be at least 1, not {args.llm_pairs_per_batch}"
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
        wanted = {"labels": "label", "pairs": "pair"}.get(FEEDBACK[args.method] or "")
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


def train(args: argparse.Namespace) -> int:
    problem = _check_args(args)
    if problem is not None:
        print(f"oni train: error: {problem}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    reporter = None
    if args.report_url:
        link = BackendLink(args.report_url, args.run_id, str(args.report_token_file.resolve()))
        reporter = Reporter(args.out, link)
        reporter.start()
    append_event(args.out, "trainer_started", f"training for {int(args.steps):,} env steps",
                 pid=os.getpid(), method=args.method, task=args.task, seed=args.seed)  # fmt: skip
    code = 1
    try:
        code = _run(args)
    finally:
        append_event(args.out, "trainer_finished", f"exit status {code}", exit_code=code)
        if reporter is not None:
            reporter.close(REPORTER_CLOSE_TIMEOUT_S)
    return code


def _run(args: argparse.Namespace) -> int:
    register_components()
    cfg, runner = make_runner(build_cfg(args))
    recorder = MetricsRecorder(args.out, cfg.train_for_env_steps)
    runner.register_observer(recorder)
    runner.register_episodic_stats_handler(recorder.on_episode)
    # Not runner.register_policy_msg_handler: in Sample Factory 2.1.1 it replaces the handler list
    # with a bare function, which breaks the runner's own step accounting.
    runner.policy_msg_handlers[TRAIN_STATS].append(recorder.on_train_stats)

    watchdog = WorkerWatchdog()
    runner.register_observer(watchdog)
    status = runner.init()
    if status == ExperimentStatus.SUCCESS:
        try:
            status = runner.run()
        finally:
            watchdog.stopping.set()
    return 0 if status == ExperimentStatus.SUCCESS else 1
