"""HTTP client of the backend's trainer endpoints (backend/api/ingest.py), with a run token.

Errors come in three kinds, because each needs a different answer from the caller:
``BackendUnavailable`` (unreachable, timed out, 5xx: retry later), ``BatchRejected`` (a 4xx
about this request's content: retrying cannot help) and ``ReportingRefused`` (401/403/404: the
token or the run is wrong, so every request would fail the same way).
"""

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

CONNECT_TIMEOUT_S = 5.0
REFUSED_STATUSES = (401, 403, 404)


class BackendUnavailable(Exception):
    """No answer now: the backend is down, slow, or failing (5xx, 408, 429)."""


class BatchRejected(Exception):
    def __init__(self, status: int, detail: Any) -> None:
        super().__init__(f"HTTP {status}: {detail}")
        self.status = status
        self.detail = detail


class ReportingRefused(Exception):
    """The backend refuses this token or run: fix the setup, then replay with ``oni report``."""


@dataclass(frozen=True)
class BackendLink:
    """Where a run reports: picklable, so it travels to the annotator process in its config.
    The token stays in its file; only the path travels."""

    url: str
    run_id: int
    token_file: str
    warm_start: bool = False


def read_token(path: str | Path) -> str:
    token = Path(path).read_text().strip()
    if not token:
        raise ValueError(f"token file {path} is empty")
    return token


class BackendClient:
    def __init__(self, link: BackendLink, timeout_s: float = 30.0) -> None:
        self.link = link
        self.http = httpx.Client(
            base_url=link.url.rstrip("/") + f"/api/runs/{link.run_id}",
            timeout=httpx.Timeout(timeout_s, connect=min(timeout_s, CONNECT_TIMEOUT_S)),
            headers={"Authorization": f"Bearer {read_token(link.token_file)}"},
        )

    def close(self) -> None:
        self.http.close()

    def ingest(self, body: bytes) -> dict[str, Any]:
        """POST one batch (its JSON, already encoded); the backend's ``{"batch_id", "applied",
        "rows"}``."""
        return self._json(
            "POST", "/ingest", content=body, headers={"Content-Type": "application/json"}
        )

    def overrides(self, after: int, limit: int) -> list[dict[str, Any]]:
        return self._json("GET", "/overrides", params={"after": after, "limit": limit})

    def warm_start(self) -> Iterator[tuple[str, float]]:
        """(caption, value) lines of the warm-start stream, as they arrive."""
        return self._label_stream("/warm-start")

    def own_labels(self) -> Iterator[tuple[str, float]]:
        """(caption, value) of every ok label this run stored in SQL, as they arrive."""
        return self._label_stream("/labels/own")

    def _label_stream(self, path: str) -> Iterator[tuple[str, float]]:
        try:
            with self.http.stream("GET", path) as response:
                self._check(response)
                for line in response.iter_lines():
                    if line:
                        record = json.loads(line)
                        yield record["caption"], float(record["value"])
        except httpx.TransportError as error:
            raise BackendUnavailable(_describe(error)) from None

    def _json(self, method: str, path: str, **kwargs: Any) -> Any:
        try:
            response = self.http.request(method, path, **kwargs)
        except httpx.TransportError as error:
            raise BackendUnavailable(_describe(error)) from None
        self._check(response)
        try:
            return response.json()
        except ValueError:
            raise BackendUnavailable("the backend's answer is not JSON") from None

    def _check(self, response: httpx.Response) -> None:
        code = response.status_code
        if code < 400:
            return
        if code >= 500 or code in (408, 429):
            raise BackendUnavailable(f"HTTP {code}")
        response.read()
        try:
            detail = response.json().get("detail")
        except (ValueError, AttributeError):
            detail = response.text[:500]
        if code in REFUSED_STATUSES:
            raise ReportingRefused(f"HTTP {code} from {response.url.path}: {detail}")
        raise BatchRejected(code, detail)


def _describe(error: Exception) -> str:
    return f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
