"""`oni train`: one APPO run on a NetHack task with an ONI reward, standalone (no backend).

Everything under ``--out`` belongs to the run: Sample Factory's checkpoints and TensorBoard
summaries, ``metrics.jsonl``, ``labels.jsonl``, ``captions.jsonl`` (caption counts),
``events.jsonl`` and ``config.json``. Starting again on the same ``--out`` resumes. With
``--report-url`` a reporter thread ships those records to the backend as well
(trainer/reporter/, docs/reporting.md). The config is trainer/config.py's; the observers are
trainer/observers.py's.
"""

import argparse
import os
import sys

from sample_factory.algo.utils.context import global_model_factory
from sample_factory.algo.utils.misc import TRAIN_STATS, ExperimentStatus
from sample_factory.envs.env_utils import register_env
from sample_factory.train import make_runner

from trainer import learner_hook
from trainer.config import ENV_NAME, build_cfg, check_args
from trainer.observers import MetricsRecorder, WorkerWatchdog
from trainer.policy.cdgpt5 import make_nethack_encoder
from trainer.reporter.client import BackendLink
from trainer.reporter.events import append_event
from trainer.reporter.reporter import Reporter
from trainer.sf_env import make_sf_env

# How long a finished trainer keeps trying to deliver its last records (then `oni report` can).
REPORTER_CLOSE_TIMEOUT_S = 30.0


def register_components() -> None:
    register_env(ENV_NAME, make_sf_env)
    global_model_factory().register_encoder_factory(make_nethack_encoder)
    learner_hook.install()


def train(args: argparse.Namespace) -> int:
    problem = check_args(args)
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
