"""Sample Factory's own flags reach its config through `oni train` (after ONI's, so they win),
are validated by its parser with the flag named, and cannot move or redefine a run."""

from pathlib import Path

import pytest

from backend.cli import main
from trainer.config import build_cfg
from trainer.sf_args import SfArgError, argv_of, validate


def _cfg(tmp_path: Path, *extra: str):  # type: ignore[no-untyped-def]
    from backend.cli import build_parser

    args, unknown = build_parser().parse_known_args(["train", "--out", str(tmp_path), *extra])
    args.sf_args = unknown
    return build_cfg(args)


def test_its_flags_reach_the_config_and_win(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, "--gamma", "0.995", "--with_wandb=True", "--wandb_project", "oni")
    assert (cfg.gamma, cfg.with_wandb, cfg.wandb_project) == (0.995, True, "oni")
    assert _cfg(tmp_path).gamma == 0.99  # the authors' value otherwise (docs/trainer.md)
    assert argv_of({"gamma": 0.995, "with_wandb": True}) == ["--gamma=0.995", "--with_wandb=True"]


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--gama", "0.9"], "gama"),  # a typo: Sample Factory's parser does not know it
        (["--gamma", "high"], "gamma"),  # a value its parser refuses
        (["--train_dir", "/tmp/elsewhere"], "train_dir"),  # would move the run
        (["--oni_beta", "3"], "oni_beta"),  # ONI's own: --beta
        (["-x"], "-x"),
    ],
)
def test_refusals_name_the_flag(argv: list[str], flag: str) -> None:
    with pytest.raises(SfArgError) as refused:
        validate(argv)
    assert refused.value.flag == flag, str(refused.value)


def test_oni_train_refuses_before_training(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["train", "--out", str(tmp_path / "run"), "--steps", "1000", "--gama", "0.9"])
    assert code == 2
    said = capsys.readouterr().err
    assert "oni train: error: Sample Factory: unrecognized arguments: --gama" in said
    assert not (tmp_path / "run").exists()  # nothing started
    with pytest.raises(SystemExit):
        main(["token", "list", "--gama", "0.9"])  # only train passes flags on
