"""API tokens."""

from pydantic import BaseModel, ConfigDict, Field

from backend.schemas.common import Role


class TokenCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=128)
    role: Role


class TokenCreated(BaseModel):
    id: int
    name: str
    role: Role
    token: str = Field(description="The secret; shown only in this response.")
