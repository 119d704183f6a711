"""Schemathesis against the published OpenAPI schema, in process, with an admin token, on SQLite
and PostgreSQL: whatever the generated input, valid or not, no operation answers with a server
error.

The SSE streams are left out (they never end), and nothing can spawn a trainer: the supervisor
is off (make_settings) and the LLM URL points at a closed port, so `/prompt-versions/try`
answers 503 at once instead of waiting for a server. Each operation gets a bounded number of
examples per generation mode, without shrinking, so the whole run takes about a minute; a failure
is reported with the request that caused it (schemathesis prints it as curl).
"""

from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from fastapi import FastAPI
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.python.asgi import shutdown_lifespans

from backend.app import create_app
from tests.support.api import create_run_row, issue_token
from tests.support.databases import make_settings
from tests.support.ports import free_port

EXAMPLES = {GenerationMode.POSITIVE: 25, GenerationMode.NEGATIVE: 15}
STREAMS = r"/stream"


@pytest.fixture
def app(database_url: str, tmp_path: Path) -> Iterator[FastAPI]:
    app = create_app(
        # A launch asks its LLM server for /models: generated URLs must not each cost seconds.
        make_settings(
            database_url,
            tmp_path,
            llm_url=f"http://127.0.0.1:{free_port()}/v1",
            llm_probe_timeout_s=0.2,
        )  # fmt: skip
    )
    try:
        yield app
    finally:
        shutdown_lifespans()  # the app's engine, before its PostgreSQL schema is dropped


def test_no_input_is_a_server_error(app: FastAPI) -> None:
    with TestClient(app) as seed:
        # Rows for the generated ids to find: a run and its token, the seeded goals and prompts.
        create_run_row(seed)
        admin = issue_token(seed, "admin")
    schema = schemathesis.openapi.from_asgi("/api/openapi.json", app).exclude(path_regex=STREAMS)
    failures: list[str] = []
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) >= 30
    for operation in operations:
        for mode, examples in EXAMPLES.items():

            @given(case=operation.as_strategy(generation_mode=mode))
            @settings(
                max_examples=examples, deadline=None, database=None,
                phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck),
            )  # fmt: skip
            def check(case: schemathesis.Case) -> None:
                case.call_and_validate(headers=admin, checks=[not_a_server_error])

            try:
                check()
            except Unsatisfiable:  # no parameters and no body: nothing to make invalid
                continue
            except Exception as failure:  # collected: one run reports every failing operation
                failures.append(
                    f"{operation.label} ({mode.value}): {type(failure).__name__}: {failure}"
                )
    assert not failures, "\n\n".join(failures)


def test_ids_past_the_sql_range_and_nul_characters_are_422s(app: FastAPI) -> None:
    """The two server errors schemathesis found first: an id past the SQL INTEGER range reached
    the driver, and a NUL reached PostgreSQL, which cannot store one."""
    with TestClient(app) as client:
        admin = issue_token(client, "admin")
        assert client.get(f"/api/runs/{2**63}").status_code == 422
        assert client.get("/api/prompt-versions", params={"goal": "a\x00"}).status_code == 422
        body = {"name": "a\x00", "role": "automation"}
        assert client.post("/api/tokens", json=body, headers=admin).status_code == 422
