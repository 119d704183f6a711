"""Every write endpoint, enumerated from the app's routes: it needs a token, the right role, and a
run token reaches its own run only. A route added later is checked without editing this file."""

import re
from collections.abc import Callable, Iterator
from typing import Any

from fastapi.routing import APIRoute
from fastapi.testclient import TestClient

from backend.api.deps import require_run_reporter
from tests.support.api import create_run_row, issue_token

WRITE_METHODS = {"POST", "PUT", "PATCH", "DELETE"}


def _calls(dependant: Any) -> Iterator[Callable[..., Any]]:
    for dependency in dependant.dependencies:
        if dependency.call is not None:
            yield dependency.call
        yield from _calls(dependency)


def _required_role(route: APIRoute) -> str | None:
    """``admin``, ``automation`` or ``run`` (the run's own token), read from the dependencies."""
    for call in _calls(route.dependant):
        if call is require_run_reporter:
            return "run"
        cells = [c.cell_contents for c in getattr(call, "__closure__", None) or ()]
        if call.__qualname__ == "require_role.<locals>.check":
            allowed = next(c for c in cells if isinstance(c, set))
            return "admin" if allowed == {"admin"} else "automation"
    return None


def _api_routes(routes: list[Any], prefix: str = "") -> Iterator[tuple[str, APIRoute]]:
    """(full path, route), through the routers the app includes under a prefix."""
    for route in routes:
        if isinstance(route, APIRoute):
            yield prefix + route.path, route
        elif (included := getattr(route, "include_context", None)) is not None:
            yield from _api_routes(included.included_router.routes, prefix + included.prefix)


def _writes(client: TestClient) -> list[tuple[str, str, str | None]]:
    writes = [
        (method, path, _required_role(route))
        for path, route in _api_routes(client.app.routes)
        for method in sorted(route.methods & WRITE_METHODS)
    ]
    # The walk found every write the published schema lists (no router missed).
    published = {
        (method.upper(), path)
        for path, operations in client.app.openapi()["paths"].items()
        for method in operations
        if method.upper() in WRITE_METHODS
    }
    assert {(m, p) for m, p, _role in writes} == published
    return writes


def _url(path: str, run_id: int) -> str:
    return re.sub(r"\{[a-z_]+\}", str(run_id), path.replace("{run_id}", str(run_id)))


def test_every_write_needs_the_right_token(client: TestClient) -> None:
    writes = _writes(client)
    assert len(writes) >= 9 and ("POST", "/api/runs/{run_id}/ingest", "run") in writes
    unguarded = [(m, p) for m, p, role in writes if role is None]
    assert not unguarded, f"write endpoints without a token check: {unguarded}"

    own_run, own_token = create_run_row(client)
    other_run, other_token = create_run_row(client)
    automation = issue_token(client, "automation")
    wrong = {"Authorization": "Bearer oni_" + "0" * 43}
    for method, path, role in writes:
        url = _url(path, own_run)

        def call(headers: dict[str, str] | None, url: str = url, method: str = method) -> int:
            return client.request(method, url, json={}, headers=headers or {}).status_code

        assert call(None) == 401, (method, path, "no token")
        assert call(wrong) == 401, (method, path, "an unknown token")
        if role == "admin":
            assert call(automation) == 403, (method, path, "automation on an admin route")
        if role in ("admin", "automation"):
            assert call(own_token) == 403, (method, path, "a run token off its reporting routes")
        if role == "run":
            assert call(automation) == 403, (method, path, "automation on a run's reporting")
            assert call(other_token) == 403, (method, path, "another run's token")
            # Its own token gets past auth (the empty body is then refused as input).
            assert call(own_token) == 422, (method, path, "the run's own token")
    # The reads a trainer makes are scoped the same way.
    for path in ("overrides", "warm-start", "labels/own"):
        url = f"/api/runs/{own_run}/{path}"
        assert client.get(url).status_code == 401, path
        assert client.get(url, headers=other_token).status_code == 403, path
        assert client.get(url, headers=own_token).status_code == 200, path
    assert other_run != own_run
