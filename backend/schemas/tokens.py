"""API tokens."""

from datetime import datetime
from typing import Literal

from pydantic import ConfigDict, Field

from backend.schemas.common import InputModel, Role, Schema


class TokenCreate(InputModel):
    name: str = Field(min_length=1, max_length=128)
    role: Role


class TokenCreated(Schema):
    id: int
    name: str
    role: Role
    token: str = Field(description="The secret; shown only in this response.")


class TokenOut(Schema):
    """A token without its secret, which only its creation showed."""

    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    role: Role | Literal["run"]
    run_id: int | None = Field(description="The one run a run token reports into.")
    created_at: datetime
    revoked_at: datetime | None = Field(description="Refused since then; null: in use.")
