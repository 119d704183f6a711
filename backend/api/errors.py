"""HTTP errors that name the request field at fault, in FastAPI's own validation-error shape."""

from typing import Literal

from fastapi import HTTPException

Where = Literal["body", "query", "path", "header"]


def field_error(status_code: int, where: Where, field: str, message: str) -> HTTPException:
    detail = [{"loc": [where, field], "msg": message, "type": "value_error"}]
    return HTTPException(status_code, detail)
