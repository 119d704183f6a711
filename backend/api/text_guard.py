"""Refuses NUL characters in a request's path and query string, before any route runs.

PostgreSQL cannot store a NUL in text (a driver error, so a 500) and SQLite's LIKE stops at one
(``q=%00`` matched every caption). Bodies are checked by ``schemas.common.InputModel``.
"""

import json
from urllib.parse import parse_qsl, unquote

from starlette.types import ASGIApp, Receive, Scope, Send

MESSAGE = "text must not contain NUL characters (\\u0000)"


class RejectNul:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        loc = _nul_in(scope) if scope["type"] == "http" else None
        if loc is None:
            await self.app(scope, receive, send)
            return
        body = json.dumps({"detail": [{"loc": loc, "msg": MESSAGE, "type": "value_error"}]})
        await send({"type": "http.response.start", "status": 422,
                    "headers": [(b"content-type", b"application/json")]})  # fmt: skip
        await send({"type": "http.response.body", "body": body.encode()})


def _nul_in(scope: Scope) -> list[str] | None:
    if "\x00" in unquote(scope.get("raw_path", b"").decode("latin-1")) or "\x00" in scope["path"]:
        return ["path"]
    query = scope.get("query_string", b"").decode("latin-1")
    for name, value in parse_qsl(query, keep_blank_values=True):
        if "\x00" in name or "\x00" in value:
            return ["query", name.replace("\x00", "")]
    return None
