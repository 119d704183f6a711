"""Errors that become a 4xx naming the request field at fault (handled in backend/app.py)."""


class FieldError(ValueError):
    def __init__(self, field: str, message: str, status: int = 422) -> None:
        super().__init__(message)
        self.field = field
        self.status = status
