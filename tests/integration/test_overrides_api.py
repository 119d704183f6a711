"""Human label overrides through the API, on both databases: auth, validation, listing."""

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend.db.models import Label, LabelOverride
from backend.db.session import make_session_factory
from tests.support.api import issue_token
from tests.support.caption_rows import add_captions, add_label, label_version


@pytest.fixture
def caption_id(client: TestClient) -> int:
    return add_captions(client, {"You kill the newt!": 3})["You kill the newt!"]


def _body(client: TestClient, caption_id: int, /, **fields: object) -> dict:
    return {"caption_id": caption_id, "prompt_version_id": label_version(client), "value": 1.0,
            "note": "killing is progress", **fields}  # fmt: skip


def _count(client: TestClient, model: type) -> int:
    with make_session_factory(client.app.state.engine)() as session:
        return session.scalar(select(func.count()).select_from(model))


def test_writing_needs_an_admin_token(client: TestClient, caption_id: int) -> None:
    body = _body(client, caption_id)
    assert client.post("/api/overrides", json=body).status_code == 401
    automation = issue_token(client, "automation")
    assert client.post("/api/overrides", json=body, headers=automation).status_code == 403
    assert _count(client, LabelOverride) == 0


def test_admin_creates_an_override_and_the_llm_label_is_untouched(
    client: TestClient, caption_id: int
) -> None:
    version = label_version(client)
    add_label(client, caption_id, version, 0.0)
    admin = issue_token(client, "admin")
    response = client.post("/api/overrides", json=_body(client, caption_id), headers=admin)
    assert response.status_code == 201, response.text
    created = response.json()
    fields = ("caption_id", "prompt_version_id", "value", "author", "note")
    assert [created[k] for k in fields] == [
        caption_id, version, 1.0, "test-admin", "killing is progress"
    ]  # fmt: skip
    with make_session_factory(client.app.state.engine)() as session:
        assert session.scalars(select(Label.value)).all() == [0.0]

    second = client.post(
        "/api/overrides", json=_body(client, caption_id, value=0.25, note=""), headers=admin
    ).json()
    listed = client.get("/api/overrides", params={"caption_id": caption_id}).json()
    assert [o["id"] for o in listed] == [second["id"], created["id"]]  # newest first
    assert client.get("/api/overrides", params={"prompt_version_id": version + 1}).json() == []
    assert len(client.get("/api/overrides", params={"limit": 1}).json()) == 1


@pytest.mark.parametrize(
    ("fields", "status", "field"),
    [
        ({"caption_id": 999999}, 404, "caption_id"),
        ({"prompt_version_id": 999999}, 404, "prompt_version_id"),
        ({"value": 1.5}, 422, "value"),
        ({"value": -0.1}, 422, "value"),
        ({"note": "x" * 2001}, 422, "note"),
        ({"author": "someone else"}, 422, "author"),  # the author is the token's name
        ({"caption_id": None}, 422, "caption_id"),
    ],
)
def test_bad_overrides_name_the_field_and_write_nothing(
    client: TestClient, caption_id: int, fields: dict, status: int, field: str
) -> None:
    admin = issue_token(client, "admin")
    response = client.post(
        "/api/overrides", json=_body(client, caption_id, **fields), headers=admin
    )
    assert response.status_code == status, response.text
    (error,) = response.json()["detail"]
    assert error["loc"] == ["body", field]
    assert _count(client, LabelOverride) == 0


def test_an_override_must_correct_a_label_prompt(client: TestClient, caption_id: int) -> None:
    admin = issue_token(client, "admin")
    pair_version = label_version(client, kind="pair")
    body = _body(client, caption_id, prompt_version_id=pair_version)
    response = client.post("/api/overrides", json=body, headers=admin)
    assert response.status_code == 422
    (error,) = response.json()["detail"]
    assert error["loc"] == ["body", "prompt_version_id"]
    assert "pair prompt" in error["msg"]
    assert _count(client, LabelOverride) == 0
