"""The base of every wire contract, the trainer's records and the backend's API alike."""

from pydantic import BaseModel, ConfigDict


class Schema(BaseModel):
    """Every wire contract. In the OpenAPI schema a response's fields are all required (the backend
    always sends them, defaults included) and a request's defaulted fields optional, which is what
    the dashboard's generated types (frontend/src/generated/openapi.ts) then say."""

    model_config = ConfigDict(json_schema_serialization_defaults_required=True)
