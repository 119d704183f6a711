"""Sample Factory's own flags, given to ``oni train`` beyond ONI's (``--gamma 0.995``,
``--with_wandb True``): they reach its parser as they are, after ours so that they win, and its
parser validates them. Refused: the flags that fix where a run lives and what it trains (its run
directory, environment, algorithm, policy), and ONI's own ``--oni_*`` settings, which have flags
of their own."""

import argparse
import re
from typing import Any, NoReturn

# Set by build_cfg from ONI's options: overriding them would move or break the run.
FIXED = frozenset({
    "env", "algo", "experiment", "train_dir", "restart_behavior", "policy_preset",
    "train_for_env_steps", "seed", "device", "save_every_sec",
})  # fmt: skip
FLAG = re.compile(r"^--(?P<name>[A-Za-z][A-Za-z0-9_]*)(?:=.*)?$", re.S)


class SfArgError(ValueError):
    """A Sample Factory flag refused; ``flag`` names it ("" when the parser did not say)."""

    def __init__(self, flag: str, message: str) -> None:
        super().__init__(message)
        self.flag = flag


def argv_of(values: dict[str, Any]) -> list[str]:
    """``{"gamma": 0.995}`` as Sample Factory's argv, ``["--gamma=0.995"]``."""
    return [f"--{name}={value}" for name, value in values.items()]


def check_names(argv: list[str]) -> None:
    """SfArgError for a token that is no Sample Factory flag ONI lets through."""
    for token in argv:
        match = FLAG.match(token)
        if token.startswith("-") and match is None:
            raise SfArgError(token, f"{token}: not a flag (Sample Factory's are --name value)")
        if match is None:
            continue  # a value
        name = match["name"]
        if name in FIXED:
            raise SfArgError(name, f"--{name} is set by oni train's own options; not passed on")
        if name.startswith("oni_"):
            raise SfArgError(name, f"--{name} is ONI's: use its oni train flag")


def raise_instead_of_exit(parser: argparse.ArgumentParser) -> None:
    """Make ``parser`` (Sample Factory's) raise SfArgError where argparse would print and exit."""

    def error(message: str) -> NoReturn:
        flag = re.search(r"--?([A-Za-z][A-Za-z0-9_]*)", message)
        raise SfArgError(flag[1] if flag else "", f"Sample Factory: {message}")

    # Sample Factory builds the parser, so it is patched, not subclassed.
    parser.error = error  # type: ignore[method-assign]


def validate(argv: list[str]) -> None:
    """SfArgError unless Sample Factory's parser takes ``argv`` (names and values), as ``oni
    train`` would pass it. Imports Sample Factory (torch with it): a caller pays that once."""
    check_names(argv)
    from sample_factory.cfg.arguments import parse_sf_args

    base = ["--env=oni_nethack", "--algo=APPO"]
    parser, _ = parse_sf_args(base)  # it parses what it is given: the flags wait for ours
    raise_instead_of_exit(parser)
    parser.parse_args([*base, *argv])
