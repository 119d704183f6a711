"""Each launchable trainer option and each reward method is declared once (trainer/methods.py):
the launch schema, the trainer command and `oni import` are derived from that declaration, so
they cannot drift from it."""

import typing
from typing import Any

import pytest
from pydantic import ValidationError

from backend.cli import build_parser
from backend.schemas.runs import RunCreate
from backend.services.jobs import launch_flags
from trainer.config import ONI_OPTIONS, check_args
from trainer.methods import LAUNCH_OPTIONS, METHOD_SPECS, REWARD_OPTIONS
from trainer.options import Option
from trainer.reporter.importer import FIELDS


def test_every_launchable_option_is_a_run_create_field_with_its_default_and_bounds() -> None:
    schema = RunCreate.model_json_schema()["properties"]
    for option in LAUNCH_OPTIONS:
        field = RunCreate.model_fields[option.name]
        assert field.default == option.default, option.name
        assert field.description == option.help, option.name
        bounds = {
            name: getattr(meta, name)
            for meta in field.metadata
            for name in ("ge", "gt", "le", "lt")
            if getattr(meta, name, None) is not None
        }
        assert bounds == option.bounds, option.name
        if option.choices:
            assert schema[option.name]["enum"] == list(option.choices), option.name
            assert typing.get_args(field.annotation) == option.choices


def test_every_knob_a_method_reads_is_a_launchable_option() -> None:
    reward_options = {o.name for o in REWARD_OPTIONS}
    launchable = {o.name for o in LAUNCH_OPTIONS}
    for spec in METHOD_SPECS.values():
        assert set(spec.knobs) <= reward_options, spec.name
        assert set(spec.reads) <= launchable, spec.name
    read = {name for spec in METHOD_SPECS.values() for name in spec.reads}
    assert read == launchable  # no launchable option that no method reads


def _other_value(option: Option) -> Any:
    """A value of the option within its bounds and choices, other than its default."""
    if option.type is bool:
        return not option.default
    if option.choices:
        return next(c for c in option.choices if c != option.default)
    low = next((b for b in (option.ge, option.gt) if b is not None), 0)
    high = next((b for b in (option.le, option.lt) if b is not None), low + 10)
    value = option.type((low + high) / 2)
    return value if value != option.default else option.type((low + value) / 2)


def test_the_trainer_command_and_oni_import_carry_every_launchable_option() -> None:
    # A value other than each default: the flag reaches the trainer's parser with it.
    changed = {option.name: _other_value(option) for option in LAUNCH_OPTIONS}
    RunCreate(**changed)  # within the launch's bounds
    args = build_parser().parse_args(["train", "--out", "x", *launch_flags(changed)])
    for option in LAUNCH_OPTIONS:
        assert getattr(args, option.name) == changed[option.name] != option.default, option.name
        assert FIELDS[option.name] == option.sf_name
    assert launch_flags({}) == []  # a run made before the options: the trainer's defaults


def test_oni_train_refuses_what_the_launch_refuses() -> None:
    """Every bounded option, just outside each bound: `oni train` names the flag (so a run it
    trained can always be imported), and the launch refuses the same value at its field."""
    checked = 0
    for option in (o for o in ONI_OPTIONS if o.cli and o.bounds):
        for name, bound in option.bounds.items():
            step = 1 if option.type is int else 0.5
            outside = bound - step if name in ("ge", "gt") else bound + step
            if name in ("gt", "lt"):
                outside = bound  # the bound itself is outside an open one
            args = build_parser().parse_args(
                ["train", "--out", "x", option.cli_flag, str(option.type(outside))]
            )
            assert (check_args(args) or "").startswith(f"{option.cli_flag} must be"), option.name
            if option.launchable:
                with pytest.raises(ValidationError, match=option.name):
                    RunCreate(**{option.name: option.type(outside)})
            checked += 1
    assert checked >= 10
