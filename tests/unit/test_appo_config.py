"""The APPO a run trains with, read from the real Sample Factory config `oni train` builds: each
value as the paper's table 2 or, where it is silent, the authors' configuration gives it
(docs/trainer.md, "APPO as the paper ran it"). Written out here rather than read from
trainer/config.py, so that a typo there or a changed Sample Factory default fails."""

from pathlib import Path

import pytest

from backend.cli import build_parser
from trainer.config import build_cfg

# The paper's table 2 and the authors' configuration (reference notes §3.1 and §2).
PAPER_APPO = {
    "algo": "APPO",
    "ppo_clip_ratio": 0.1,
    "ppo_clip_value": 1.0,
    "num_epochs": 1,
    "max_grad_norm": 4.0,
    "value_loss_coeff": 0.5,
    "exploration_loss": "entropy",
    "exploration_loss_coeff": 0.003,
    "with_vtrace": True,
    "vtrace_rho": 1.0,
    "vtrace_c": 1.0,
    "gamma": 0.99,
    "normalize_returns": False,
    "optimizer": "adam",
    "adam_beta1": 0.9,
    "adam_beta2": 0.999,
    "adam_eps": 1e-6,
    "learning_rate": 1e-4,
    "lr_schedule": "constant",
    "rollout": 32,
    "recurrence": 32,
    "num_batches_per_epoch": 1,
    "max_policy_lag": 10_000,
    "worker_num_splits": 2,
    "kl_loss_coeff": 0.0,
    "use_rnn": True,
    "rnn_type": "gru",
    "rnn_num_layers": 1,
    "nonlinearity": "elu",
    "policy_initialization": "orthogonal",
    "reward_scale": 1.0,
    "reward_clip": 10.0,
    "value_bootstrap": False,
    "normalize_input": False,
}
# Paper scale (table 2: 480 environments, batch 4096), and the CPU preset's.
SCALE = {
    "cdgpt5": {"envs": 480, "batch_size": 4096, "rnn_size": 512},
    "small": {"envs": 8, "batch_size": 256, "rnn_size": 64},
}


@pytest.mark.parametrize("preset", sorted(SCALE))
@pytest.mark.parametrize("method", ["none", "classification", "ranking"])
def test_every_appo_value_is_the_papers(tmp_path: Path, preset: str, method: str) -> None:
    args = build_parser().parse_args(
        ["train", "--out", str(tmp_path), "--preset", preset, "--method", method]
    )
    cfg = build_cfg(args)
    assert {key: getattr(cfg, key) for key in PAPER_APPO} == PAPER_APPO
    scale = SCALE[preset]
    assert cfg.num_workers * cfg.num_envs_per_worker == scale["envs"]
    assert (cfg.batch_size, cfg.rnn_size) == (scale["batch_size"], scale["rnn_size"])
