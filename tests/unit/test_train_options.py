"""`oni train`'s options reach Sample Factory's config (what the learner and annotator processes
read) with the value the user gave, for every option in the one table that declares them."""

from pathlib import Path

import pytest

from backend.cli import build_parser
from trainer.annotator.options import annotator_config
from trainer.config import ONI_OPTIONS, build_cfg, check_args
from trainer.methods import LABEL_SOURCES, is_reward_free, paper_beta


def _cfg(tmp_path: Path, *argv: str):
    return build_cfg(build_parser().parse_args(["train", "--out", str(tmp_path), *argv]))


def test_given_values_reach_the_config(tmp_path: Path) -> None:
    cfg = _cfg(
        tmp_path,
        "--task", "oracle", "--method", "classification", "--beta", "0.25", "--eta", "0.3",
        "--no-threshold", "--warm-start", "--annotation-order", "frequency",
        "--annotation-queue-size", "7", "--llm-url", "http://llm:8000/v1", "--llm-mode", "score",
        "--motif-model", "model.pt", "--max-episode-steps", "50", "--run-id", "9",
        "--pairs-per-batch", "40",
    )  # fmt: skip
    assert (cfg.oni_task, cfg.oni_method, cfg.oni_beta, cfg.oni_eta) == (
        "oracle", "classification", 0.25, 0.3,
    )  # fmt: skip
    assert cfg.oni_threshold is False and cfg.oni_warm_start is True
    assert (cfg.oni_max_episode_steps, cfg.oni_run_id) == (50, 9)
    assert cfg.oni_motif_model == str(Path("model.pt").resolve())  # absolute for other processes
    annotator = annotator_config(cfg)
    assert (annotator.order, annotator.queue_size) == ("frequency", 7)
    assert (annotator.url, annotator.mode) == ("http://llm:8000/v1", "score")
    assert annotator.pairs_per_batch == 40
    assert LABEL_SOURCES["scripted"](cfg, "pairs").sampler.per_offer == 40


def test_pairs_per_batch_below_1_is_refused_before_anything_starts(tmp_path: Path) -> None:
    args = build_parser().parse_args(["train", "--out", str(tmp_path), "--pairs-per-batch", "0"])
    assert check_args(args) == "--pairs-per-batch must be at least 1, not 0"


def test_defaults(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, "--method", "ranking", "--task", "score")
    assert cfg.oni_beta == paper_beta("ranking", "score")
    assert cfg.oni_threshold is True and cfg.oni_warm_start is False
    assert cfg.oni_count_exponent == 3.0  # a config-only option
    assert cfg.oni_motif_model == "" and cfg.oni_max_episode_steps is None
    for option in ONI_OPTIONS:
        assert hasattr(cfg, option.sf_name), option.name


def test_paper_beta_of_the_reward_free_agent_is_the_sparse_tasks() -> None:
    # Appendix A: Score has its own β; "all the other sparse-reward tasks and the reward-free
    # agent" share the other. Reward-free is the Score task with extrinsic coefficient 0.
    for method, score, sparse in (("classification", 0.1, 0.4), ("retrieval", 0.1, 0.5),
                                  ("ranking", 0.05, 0.05)):  # fmt: skip
        assert paper_beta(method, "score") == paper_beta(method, "score", 0.1) == score
        assert paper_beta(method, "score", ext_coeff=0.0) == sparse
        assert paper_beta(method, "oracle") == paper_beta(method, "oracle", 0.0) == sparse
    assert is_reward_free("score", 0.0) and not is_reward_free("score", None)
    assert not is_reward_free("oracle", 0.0)  # the sparse task without its reward: not the paper's


def test_ext_coeff_0_on_score_trains_with_the_reward_free_beta(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, "--task", "score", "--method", "classification", "--ext-coeff", "0")
    assert (cfg.oni_ext_coeff, cfg.oni_beta) == (0.0, 0.4)
    given = _cfg(tmp_path, "--method", "retrieval", "--ext-coeff", "0", "--beta", "0.2")
    assert (given.oni_ext_coeff, given.oni_beta) == (0.0, 0.2)
    assert _cfg(tmp_path, "--method", "retrieval").oni_ext_coeff == 0.1


def test_llm_server_from_the_environment_like_the_backend(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ONI_LLM_URL", "http://vllm:8000/v1")
    monkeypatch.setenv("ONI_LLM_MODEL", "Qwen/Qwen2.5-7B-Instruct")
    annotator = annotator_config(_cfg(tmp_path))
    assert (annotator.url, annotator.model) == ("http://vllm:8000/v1", "Qwen/Qwen2.5-7B-Instruct")
    given = annotator_config(_cfg(tmp_path, "--llm-url", "http://other:1/v1"))
    assert given.url == "http://other:1/v1"  # the flag wins over the environment


def test_help_shows_each_default(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert "--eta ETA classification threshold (default: 0.5)" in text
    assert "($ONI_LLM_URL when set)" in text
    assert "(default: None)" not in text and "(default: False)" not in text


@pytest.mark.parametrize("method", ["classification", "ranking"])
def test_reward_models_train_and_score_on_the_policy_device(
    tmp_path: Path, method: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """One setting, --device, places the policy (Sample Factory's policy_device) and the reward
    model. No GPU here: the resolution is made to answer the meta device, which no default
    would give, and the model's weights must be there."""
    import torch
    from sample_factory.algo.utils import shared_buffers

    from trainer.methods import make_method

    asked = []

    def policy_device(cfg, policy_id):  # type: ignore[no-untyped-def]
        asked.append((cfg.device, policy_id))
        return torch.device("meta")

    monkeypatch.setattr(shared_buffers, "policy_device", policy_device)
    reward = make_method(_cfg(tmp_path, "--method", method, "--device", "gpu"))
    assert asked == [("gpu", 0)]
    assert {p.device.type for p in reward.train_model.parameters()} == {"meta"}
    reward.close()


@pytest.mark.parametrize(
    ("args", "device", "floor", "share"),
    [
        # A GPU: the paper's continuous cadence, where a step costs the CPU little.
        ((), "cuda", 1.0, 1.0),
        # The CPU: the feedback thread rests as long as it trains (idle cycles' memory traffic).
        ((), "cpu", 0.5, 0.5),
        (("--rm-floor", "0.25", "--rm-cpu-share", "0.75"), "cuda", 0.25, 0.75),
        (("--rm-floor", "0", "--rm-cpu-share", "1"), "cpu", 0.0, 1.0),
    ],
)
def test_the_reward_models_floor_and_cpu_share_follow_the_device_unless_set(
    tmp_path: Path, args: tuple[str, ...], device: str, floor: float, share: float
) -> None:
    import torch

    from trainer.methods import rm_cpu_share, rm_floor

    cfg = _cfg(tmp_path, "--method", "classification", *args)
    assert rm_floor(cfg, torch.device(device)) == floor
    assert rm_cpu_share(cfg, torch.device(device)) == share
