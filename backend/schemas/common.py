"""Shared field types of the wire contracts."""

from typing import Literal

from pydantic import Field

PromptKind = Literal["label", "pair"]
Role = Literal["admin", "automation"]  # roles a person can hand out; runs get their own
NAME_PATTERN = r"^[a-z0-9][a-z0-9_-]*$"
Name = Field(min_length=1, max_length=64, pattern=NAME_PATTERN)
