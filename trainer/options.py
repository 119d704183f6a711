"""`oni train`'s ONI options, each declared once for both parsers that read it: the user-facing
CLI (``--eta``, ``--llm-url``) and Sample Factory's config (``--oni_eta``, ``--oni_llm_url``),
which is what reaches the learner and annotator processes (``cfg.oni_eta``).

Booleans become ``--no-<name>`` on the CLI when they default to on, ``--<name>`` when off. Paths
reach Sample Factory absolute (``""`` for none): other processes, with other working directories,
open them, and ``config.json`` records which files a run used.

An option marked ``launchable`` is one a launch may set per run: the backend derives its
``RunCreate`` field (with the bounds below, and ``help`` as its description), its flag in the
trainer command, its key in ``oni import`` and its field in the launch form (via /api/defaults)
from this declaration alone (docs/architecture.md, "Recipes").
"""

import argparse
import operator
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# A bound's name (pydantic's) -> how a refusal says it, and the test a value must pass.
_BOUND_TESTS = {
    "ge": ("at least", operator.ge), "gt": ("above", operator.gt),
    "le": ("at most", operator.le), "lt": ("below", operator.lt),
}  # fmt: skip


@dataclass(frozen=True)
class Option:
    name: str  # the config field is cfg.oni_<name>; the CLI's dest is <name>
    type: type
    default: Any
    help: str = ""
    choices: tuple[str, ...] | None = None
    flag: str | None = None  # default --<name with dashes>
    metavar: str | None = None
    cli: bool = True  # False: a Sample Factory setting only
    env: str | None = None  # an environment variable that, when set, is the CLI's default
    launchable: bool = False  # a launch may set it per run (RunCreate, the form)
    title: str = ""  # the launch form's label (default: the name)
    # Bounds a launch is validated with (RunCreate's ge / gt / le / lt), None: unbounded.
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None

    @property
    def bounds(self) -> dict[str, float]:
        """The bounds given, by pydantic's names: {"gt": 0, "le": 1}."""
        given = {"ge": self.ge, "gt": self.gt, "le": self.le, "lt": self.lt}
        return {name: bound for name, bound in given.items() if bound is not None}

    def out_of_bounds(self, value: Any) -> str | None:
        """What is wrong with ``value`` by the bounds, or None: ``oni train`` refuses what the
        API would."""
        if value is None:
            return None
        for name, bound in self.bounds.items():
            word, holds = _BOUND_TESTS[name]
            if not holds(value, bound):
                return f"{self.cli_flag} must be {word} {bound:g}, not {value:g}"
        return None

    @property
    def cli_default(self) -> Any:
        """The default shown and used by the CLI: the environment variable's value when set."""
        given = os.environ.get(self.env) if self.env else None
        return self.default if given in (None, "") else self.type(given)

    @property
    def sf_name(self) -> str:
        return f"oni_{self.name}"

    @property
    def cli_flag(self) -> str:
        if self.flag:
            return self.flag
        dashed = self.name.replace("_", "-")
        return f"--no-{dashed}" if self.type is bool and self.default else f"--{dashed}"

    def add_to_cli(self, group: Any) -> None:
        if self.type is bool:
            action = "store_false" if self.default else "store_true"
            group.add_argument(self.cli_flag, dest=self.name, action=action, help=self.help)
            return
        help = f"{self.help} (${self.env} when set)" if self.env else self.help
        group.add_argument(
            self.cli_flag, dest=self.name, type=self.type, default=self.cli_default,
            choices=self.choices, metavar=self.metavar, help=help,
        )  # fmt: skip

    def add_to_sf(self, parser: Any) -> None:
        # Here, not at the top: `oni --help` and `oni token` must not load torch with SF.
        from sample_factory.utils.utils import str2bool

        kind = {bool: str2bool, Path: str}.get(self.type, self.type)
        default = "" if self.type is Path else self.default
        parser.add_argument(f"--{self.sf_name}", type=kind, default=default, choices=self.choices)

    def sf_value(self, value: Any) -> Any:
        if self.type is Path:
            return str(Path(value).resolve()) if value else ""
        return value


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` shows each option's default, except where it has none or is a flag."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or isinstance(action.default, bool):
            return action.help
        return super()._get_help_string(action)


def add_cli_options(parser: argparse.ArgumentParser, title: str, options: Iterable[Option]) -> None:
    group = parser.add_argument_group(title)
    for option in options:
        if option.cli:
            option.add_to_cli(group)


def add_sf_options(parser: Any, options: Iterable[Option]) -> None:
    for option in options:
        option.add_to_sf(parser)


def sf_values(args: argparse.Namespace, options: Iterable[Option]) -> dict[str, Any]:
    """CLI values as Sample Factory arguments; None (not given, no default) keeps SF's default."""
    values = {o.sf_name: o.sf_value(getattr(args, o.name)) for o in options if o.cli}
    return {name: value for name, value in values.items() if value is not None}
