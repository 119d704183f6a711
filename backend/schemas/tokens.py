"""API tokens."""

from pydantic import BaseModel, Field

from backend.schemas.common import InputModel, Role


class TokenCreate(InputModel):
    name: str = Field(min_length=1, max_length=128)
    role: Role


class TokenCreated(BaseModel):
    id: int
    name: str
    role: Role
    token: str = Field(description="The secret; shown only in this response.")
