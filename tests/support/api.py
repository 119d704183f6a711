"""Tokens and run rows for API tests, and the header fixtures built on them."""

import pytest
from fastapi.testclient import TestClient

from backend.db.session import make_session_factory
from backend.services.tokens import create_token


def issue_token(test_client: TestClient, role: str) -> dict[str, str]:
    with make_session_factory(test_client.app.state.engine)() as session:
        _token, secret = create_token(session, f"test-{role}", role)
        session.commit()
    return {"Authorization": f"Bearer {secret}"}


@pytest.fixture
def admin_headers(sqlite_client: TestClient) -> dict[str, str]:
    return issue_token(sqlite_client, "admin")


@pytest.fixture
def automation_headers(sqlite_client: TestClient) -> dict[str, str]:
    return issue_token(sqlite_client, "automation")


def create_run_row(test_client: TestClient, **fields: object) -> tuple[int, dict[str, str]]:
    """A run row (no process behind it) and the headers of its own run token, for tests of the
    trainer-facing endpoints. The run pins goal default's newest label prompt unless told."""

    from backend.db.models import Run
    from backend.services.prompts import production_version

    with make_session_factory(test_client.app.state.engine)() as session:
        if "prompt_version_id" not in fields:
            fields["prompt_version_id"] = production_version(session, "default", "label").id
        defaults: dict[str, object] = {
            "name": "test-run", "task": "score", "method": "retrieval", "status": "starting",
            "llm_model": "test-model",
        }  # fmt: skip
        run = Run(**{**defaults, **fields})
        session.add(run)
        session.flush()
        _token, secret = create_token(session, f"run-{run.id}", "run", run_id=run.id)
        session.commit()
        return run.id, {"Authorization": f"Bearer {secret}"}
