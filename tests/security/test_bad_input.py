"""Bad input on both databases: template tricks, SQL metacharacters in search, oversized payloads
and pages, unknown fields. Each is a 4xx naming the field (or is taken literally), never a 500,
and writes nothing."""

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend.db.models import Caption, PromptVersion, Run
from backend.db.session import make_session_factory
from backend.schemas.ingest import MAX_BODY_BYTES
from tests.support.api import create_run_row, issue_token
from tests.support.caption_rows import add_captions
from trainer.annotator.prompts import PromptSpec

TRICKS = "{caption.__class__} {0} {caption!r} {{caption}} %s %(caption)s ${caption}"


def _count(client: TestClient, table: type) -> int:
    with make_session_factory(client.app.state.engine)() as session:
        return session.scalar(select(func.count()).select_from(table))


def _field(response) -> str:
    assert response.status_code == 422, response.text
    return response.json()["detail"][0]["loc"][-1]


def test_format_string_tricks_are_refused_or_rendered_literally(client: TestClient) -> None:
    admin = issue_token(client, "admin")
    parent = client.get("/api/prompt-versions", params={"goal": "default"}).json()[0]["id"]
    before = _count(client, PromptVersion)
    # Without a plain {caption}, none of the tricks counts as the placeholder: refused.
    for template in ("{caption.__class__}", "{0}", "{caption!r}", "{caption:>10}", "%s"):
        response = client.post(
            "/api/prompt-versions", json={"parent_id": parent, "template": template}, headers=admin
        )
        assert _field(response) == "template", template
    assert _count(client, PromptVersion) == before

    created = client.post(
        "/api/prompt-versions",
        json={"parent_id": parent, "template": f"Rate: {{caption}}\n{TRICKS}"},
        headers=admin,
    )
    assert created.status_code == 201, created.text
    version = created.json()
    spec = PromptSpec(
        goal="default", kind="label", system_prompt=version["system_prompt"],
        template=version["template"], id=version["id"],
    )  # fmt: skip
    caption = "{caption} {0} %s <b>"  # game text with braces is inserted verbatim, never rescanned
    rendered = spec.messages(caption=caption)[1]["content"]
    expected = f"{{caption.__class__}} {{0}} {{caption!r}} {{{caption}}} %s %(caption)s ${caption}"
    assert rendered == f"Rate: {caption}\n{expected}"


@pytest.mark.parametrize(
    ("q", "expected"),
    [
        ("'; DROP TABLE captions; --", {"'; DROP TABLE captions; --"}),
        ("' OR '1'='1", set()),
        ("%' OR 1=1 --", set()),
        ("\\%", {"50\\% off"}),
        ("[a-z]", {"regex [a-z]*"}),
        ("*", {"regex [a-z]*"}),
    ],
)
def test_sql_metacharacters_in_search_match_literally(
    client: TestClient, q: str, expected: set[str]
) -> None:
    add_captions(
        client,
        {"'; DROP TABLE captions; --": 1, "50\\% off": 1, "regex [a-z]*": 1, "plain": 1},
    )
    response = client.get("/api/captions", params={"q": q, "limit": 500})
    assert response.status_code == 200, response.text
    assert {item["text"] for item in response.json()["items"]} == expected
    assert _count(client, Caption) == 4


def test_a_nul_in_search_is_a_422_naming_q(client: TestClient) -> None:
    add_captions(client, {"plain": 1})
    assert _field(client.get("/api/captions", params={"q": "a\x00"})) == "q"


@pytest.mark.parametrize(
    ("path", "params", "field"),
    [
        ("/api/captions", {"limit": 501}, "limit"),
        ("/api/captions", {"limit": 0}, "limit"),
        ("/api/captions", {"q": "x" * 10_000}, "q"),
        ("/api/runs/{run}/metrics", {"key": "fps", "max_points": 10**9}, "max_points"),
        ("/api/runs/{run}/events", {"limit": 10**6}, "limit"),
        ("/api/runs", {"limit": 10**6}, "limit"),
        ("/api/compare", {"key": "fps", "run": "{run}", "grid": 10**9}, "grid"),
    ],
)
def test_oversized_pages_are_a_422_naming_the_field(
    client: TestClient, path: str, params: dict, field: str
) -> None:
    run_id, _headers = create_run_row(client)
    params = {k: str(v).replace("{run}", str(run_id)) for k, v in params.items()}
    response = client.get(path.replace("{run}", str(run_id)), params=params)
    assert _field(response) == field


def test_an_oversized_ingest_body_is_a_413_before_it_is_read(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    response = client.post(
        f"/api/runs/{run_id}/ingest",
        content=b"{}",
        headers={**headers, "Content-Type": "application/json",
                 "Content-Length": str(MAX_BODY_BYTES + 1)},
    )  # fmt: skip
    assert response.status_code == 413
    too_many = [{"key": "k", "env_step": i, "wall_time": 1.0, "value": 1.0} for i in range(50_001)]
    batch = {"batch_id": "metrics.jsonl:0-1", "metrics": too_many}
    response = client.post(f"/api/runs/{run_id}/ingest", json=batch, headers=headers)
    assert _field(response) == "metrics"


@pytest.mark.parametrize(
    ("path", "role", "body"),
    [
        ("/api/runs", "automation", {"steps": 1000, "colour": "red"}),
        ("/api/goals", "admin", {"name": "g", "description": "d", "colour": "red"}),
        ("/api/tokens", "admin", {"name": "bot", "role": "automation", "colour": "red"}),
        ("/api/overrides", "admin",
         {"caption_id": 1, "prompt_version_id": 1, "value": 1.0, "colour": "red"}),
        ("/api/runs/{run}/ingest", "run", {"batch_id": "x:0-1", "colour": "red"}),
        ("/api/runs/{run}/ingest", "run",
         {"batch_id": "x:0-1", "metrics": [
             {"key": "k", "env_step": 0, "wall_time": 1.0, "value": 1.0, "colour": "red"}]}),
    ],
)  # fmt: skip
def test_unknown_fields_are_refused(client: TestClient, path: str, role: str, body: dict) -> None:
    run_id, run_headers = create_run_row(client)
    headers = run_headers if role == "run" else issue_token(client, role)
    runs = _count(client, Run)
    response = client.post(path.replace("{run}", str(run_id)), json=body, headers=headers)
    assert _field(response) == "colour"
    assert _count(client, Run) == runs
