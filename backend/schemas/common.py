"""Shared field types of the wire contracts."""

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, model_validator

from oni_core.schema import Schema

PromptKind = Literal["label", "pair"]
Role = Literal["admin", "automation"]  # roles a person can hand out; runs get their own
NAME_PATTERN = r"^[a-z0-9][a-z0-9_-]*$"
Name = Field(min_length=1, max_length=64, pattern=NAME_PATTERN)

# Ids are SQL INTEGER columns (PostgreSQL int4): a larger number must be a 422, not a driver error.
SQL_INT_MAX = 2**31 - 1
Id = Annotated[int, Field(ge=1, le=SQL_INT_MAX)]
Offset = Annotated[int, Field(ge=0, le=SQL_INT_MAX)]


def nul_path(value: Any, path: str = "") -> str | None:
    """Where a NUL character hides in parsed JSON (``labels.3.caption``), or None. PostgreSQL
    cannot store one in text, and SQLite's LIKE stops at it."""
    if isinstance(value, str):
        return path if "\x00" in value else None
    if not isinstance(value, dict | list):
        return None
    items = value.items() if isinstance(value, dict) else enumerate(value)
    for key, item in items:
        found = nul_path(key, path) if isinstance(key, str) and "\x00" in key else None
        found = found or nul_path(item, f"{path}.{key}" if path else str(key))
        if found is not None:
            return found
    return None


class InputModel(Schema):
    """A request body: unknown fields refused, no NUL characters in any text."""

    model_config = ConfigDict(extra="forbid")

    @model_validator(mode="before")
    @classmethod
    def _no_nul(cls, data: Any) -> Any:
        where = nul_path(data) if isinstance(data, dict | list) else None
        if where is not None:
            raise ValueError(f"{where}: text must not contain NUL characters (\\u0000)")
        return data
