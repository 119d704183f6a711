"""Goals and prompt versions through the API: seeded defaults, immutable versions, validation."""

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select, text
from sqlalchemy.orm import Session

from backend.db import migrate
from backend.db.models import Goal, ImmutableRowError, PromptVersion
from backend.db.session import make_engine, make_session_factory
from backend.services.prompts import production_version
from oni_core.templates import render
from tests.support.api import issue_token


def _versions(client: TestClient, **params: str) -> list[dict]:
    response = client.get("/api/prompt-versions", params=params)
    assert response.status_code == 200
    return response.json()


def _count_versions(client: TestClient) -> int:
    with make_session_factory(client.app.state.engine)() as session:
        return session.scalar(select(func.count(PromptVersion.id)))


def test_seeded_goals_and_paper_prompts(client: TestClient) -> None:
    goals = client.get("/api/goals").json()
    assert [g["name"] for g in goals] == ["default", "combat", "gold"]
    assert goals[1]["description"].startswith("Prefer agents that engage in combat")

    versions = _versions(client)
    assert {(v["goal"], v["kind"], v["version"]) for v in versions} == {
        (goal, kind, 1) for goal in ("default", "combat", "gold") for kind in ("label", "pair")
    }
    label = _versions(client, goal="default", kind="label")[0]
    assert label["system_prompt"].startswith("You are a helpful and honest judge")
    assert label["parser"] == "label_tag"
    rendered = render(label["template"], {"caption": "You kill the newt!"})
    assert 'Please rate this message: {"You kill the newt!"}' in rendered
    assert "<label> [FOO/BAR] </label>" in rendered

    gold_pair = _versions(client, goal="gold", kind="pair")[0]
    assert gold_pair["parser"] == "best_description"
    assert "Prefer agents that maximize their gold." in gold_pair["template"]
    assert '"description_2":\n"{caption_2}"' in gold_pair["template"]


def test_seeding_is_idempotent(sqlite_url: str, tmp_path) -> None:
    from backend.app import create_app
    from tests.support.databases import make_settings

    for _ in range(2):
        with TestClient(create_app(make_settings(sqlite_url, tmp_path))) as client:
            assert len(client.get("/api/goals").json()) == 3
            assert len(_versions(client)) == 6


def test_edit_creates_child_version_and_keeps_parent(
    sqlite_client: TestClient, admin_headers: dict[str, str]
) -> None:
    parent = _versions(sqlite_client, goal="combat", kind="label")[0]
    new_template = parent["template"].replace("Example 4", "Example four")
    response = sqlite_client.post(
        "/api/prompt-versions",
        json={"parent_id": parent["id"], "template": new_template, "note": "reword"},
        headers=admin_headers,
    )
    assert response.status_code == 201, response.text
    child = response.json()
    assert (child["goal"], child["kind"], child["version"]) == ("combat", "label", 2)
    assert child["parent_id"] == parent["id"]
    assert child["template"] == new_template
    assert child["system_prompt"] == parent["system_prompt"]  # inherited
    assert child["author"] == "test-admin"

    assert sqlite_client.get(f"/api/prompt-versions/{parent['id']}").json() == parent
    assert [v["version"] for v in _versions(sqlite_client, goal="combat", kind="label")] == [2, 1]


@pytest.mark.parametrize("method", ["put", "patch", "delete"])
def test_versions_cannot_be_changed_through_the_api(
    sqlite_client: TestClient, admin_headers: dict[str, str], method: str
) -> None:
    version = _versions(sqlite_client)[0]
    response = sqlite_client.request(
        method.upper(),
        f"/api/prompt-versions/{version['id']}",
        json={"template": "x {caption}"},
        headers=admin_headers,
    )
    assert response.status_code == 405
    assert sqlite_client.get(f"/api/prompt-versions/{version['id']}").json() == version


def test_versions_cannot_be_changed_in_the_store(client: TestClient) -> None:
    with make_session_factory(client.app.state.engine)() as session:
        version = session.scalars(select(PromptVersion)).first()
        version.template = "changed {caption}"
        with pytest.raises(ImmutableRowError, match="immutable"):
            session.commit()


@pytest.mark.parametrize(
    ("template", "message"),
    [
        ("Rate this: {captoin}", "unknown placeholder {captoin}"),
        ("Rate this message.", "missing placeholder {caption}"),
        ("{caption_1} vs {caption_2}", "unknown placeholder {caption_1}, {caption_2}"),
    ],
)
def test_invalid_template_is_rejected_and_nothing_written(
    sqlite_client: TestClient, admin_headers: dict[str, str], template: str, message: str
) -> None:
    parent = _versions(sqlite_client, goal="default", kind="label")[0]
    before = _count_versions(sqlite_client)
    response = sqlite_client.post(
        "/api/prompt-versions",
        json={"parent_id": parent["id"], "template": template},
        headers=admin_headers,
    )
    assert response.status_code == 422
    (error,) = response.json()["detail"]
    assert error["loc"] == ["body", "template"]
    assert message in error["msg"]
    assert _count_versions(sqlite_client) == before


def test_first_version_of_a_new_goal(
    sqlite_client: TestClient, admin_headers: dict[str, str]
) -> None:
    goal = {"name": "descend", "description": "Prefer agents that go down the stairs."}
    assert sqlite_client.post("/api/goals", json=goal, headers=admin_headers).status_code == 201
    assert sqlite_client.post("/api/goals", json=goal, headers=admin_headers).status_code == 409

    spec = {"goal": "descend", "kind": "pair", "template": "A: {caption_1}\nB: {caption_2}"}
    response = sqlite_client.post("/api/prompt-versions", json=spec, headers=admin_headers)
    assert response.status_code == 201, response.text
    assert (response.json()["version"], response.json()["parser"]) == (1, "best_description")
    # A second unparented version would fork the history; edits must name their parent.
    again = sqlite_client.post("/api/prompt-versions", json=spec, headers=admin_headers)
    assert again.status_code == 409
    assert again.json()["detail"][0]["loc"] == ["body", "parent_id"]


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"goal": "default"}, "body"),
        ({"parent_id": 1, "goal": "default", "template": "{caption}"}, "body"),
        ({"goal": "nope", "kind": "label", "template": "{caption}"}, "goal"),
        ({"parent_id": 999, "template": "{caption}"}, "parent_id"),
        ({"goal": "default", "kind": "ranking", "template": "{caption}"}, "kind"),
        ({"parent_id": 1, "template": "{caption}", "colour": "red"}, "colour"),
    ],
)
def test_bad_version_requests_name_the_field(
    sqlite_client: TestClient, admin_headers: dict[str, str], body: dict, field: str
) -> None:
    before = _count_versions(sqlite_client)
    response = sqlite_client.post("/api/prompt-versions", json=body, headers=admin_headers)
    assert response.status_code in (404, 422)
    assert field in response.json()["detail"][0]["loc"]
    assert _count_versions(sqlite_client) == before


def test_a_saved_version_is_launched_only_once_promoted(client: TestClient) -> None:
    """Saving a draft changes no later launch; promoting it does, and promoting the old one
    again rolls back. Runs keep the version they pinned."""
    admin = issue_token(client, "admin")
    (v1,) = _versions(client, goal="default", kind="label")
    assert v1["production"] is True  # the seeded version
    saved = client.post(
        "/api/prompt-versions", headers=admin,
        json={"parent_id": v1["id"], "template": v1["template"] + "\nBe brief.", "note": "draft"},
    )  # fmt: skip
    assert saved.status_code == 201 and saved.json()["production"] is False
    v2 = saved.json()

    def launched_version() -> int:
        body = {"task": "score", "method": "retrieval", "label_source": "scripted"}
        run = client.post("/api/runs", json=body, headers=admin).json()["runs"][0]
        return run["prompt_version_id"]

    first = launched_version()
    assert first == v1["id"]  # saving did not change what launches pin
    promoted = client.post(f"/api/prompt-versions/{v2['id']}/promote", headers=admin)
    assert promoted.status_code == 200 and promoted.json()["production"] is True
    assert {v["id"]: v["production"] for v in _versions(client, goal="default", kind="label")} == {
        v1["id"]: False, v2["id"]: True,
    }  # fmt: skip
    assert launched_version() == v2["id"]
    client.post(f"/api/prompt-versions/{v1['id']}/promote", headers=admin)  # the rollback
    assert launched_version() == v1["id"]
    # Another kind and goal are untouched; and promoting needs the admin role.
    assert all(v["production"] for v in _versions(client, goal="combat"))
    automation = issue_token(client, "automation")
    refused = client.post(f"/api/prompt-versions/{v2['id']}/promote", headers=automation)
    assert refused.status_code == 403
    assert client.post("/api/prompt-versions/9999/promote", headers=admin).status_code == 404


def test_migration_0009_promotes_each_goals_newest_version(database_url: str) -> None:
    """An existing deployment launches after the upgrade what it launched before."""
    migrate.upgrade(database_url, "0008")
    engine = make_engine(database_url)
    try:
        with make_session_factory(engine)() as session:
            seed_defaults_0008(session)
        migrate.upgrade(database_url)
        with make_session_factory(engine)() as session:
            for kind in ("label", "pair"):
                newest = session.scalar(
                    select(PromptVersion).join(Goal)
                    .where(Goal.name == "default", PromptVersion.kind == kind)
                    .order_by(PromptVersion.version.desc()).limit(1)
                )  # fmt: skip
                assert production_version(session, "default", kind).id == newest.id
    finally:
        engine.dispose()


def seed_defaults_0008(session: Session) -> None:
    """Two label versions of the default goal, as a deployment before 0009 would hold them."""
    session.execute(text("INSERT INTO goals (name, description, created_at) "
                         "VALUES ('default', 'd', CURRENT_TIMESTAMP)"))  # fmt: skip
    goal_id = session.scalar(text("SELECT id FROM goals WHERE name = 'default'"))
    for kind, version in (("label", 1), ("label", 2), ("pair", 1)):
        session.execute(
            text("INSERT INTO prompt_versions (goal_id, kind, version, system_prompt, template, "
                 "parser, author, note, created_at) VALUES (:g, :k, :v, '', '{caption}', 'x', "
                 "'a', '', CURRENT_TIMESTAMP)"),
            {"g": goal_id, "k": kind, "v": version},
        )  # fmt: skip
    session.commit()
