"""Token auth: every write needs a token, roles are enforced, secrets are never stored."""

import hashlib

from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.db.models import Token
from backend.db.session import make_session_factory

WRITES = [
    ("/api/goals", {"name": "g1", "description": "d"}),
    ("/api/prompt-versions", {"parent_id": 1, "template": "{caption}"}),
    ("/api/tokens", {"name": "bot", "role": "automation"}),
]


def test_writes_without_a_token_are_401(sqlite_client: TestClient) -> None:
    for path, body in WRITES:
        response = sqlite_client.post(path, json=body)
        assert response.status_code == 401, path
        assert response.headers["www-authenticate"] == "Bearer"
        bad = sqlite_client.post(path, json=body, headers={"Authorization": "Bearer oni_nope"})
        assert bad.status_code == 401, path


def test_automation_role_cannot_do_admin_writes(
    sqlite_client: TestClient, automation_headers: dict[str, str]
) -> None:
    for path, body in WRITES:
        response = sqlite_client.post(path, json=body, headers=automation_headers)
        assert response.status_code == 403, path
        assert "admin role" in response.json()["detail"]
    assert [g["name"] for g in sqlite_client.get("/api/goals").json()] == [
        "default",
        "combat",
        "gold",
    ]


def test_admin_creates_a_token_that_works_and_is_stored_hashed(
    sqlite_client: TestClient, admin_headers: dict[str, str]
) -> None:
    response = sqlite_client.post(
        "/api/tokens", json={"name": "ci-bot", "role": "automation"}, headers=admin_headers
    )
    assert response.status_code == 201
    secret = response.json()["token"]
    assert secret.startswith("oni_") and len(secret) > 40

    with make_session_factory(sqlite_client.app.state.engine)() as session:
        stored = session.scalar(select(Token).where(Token.name == "ci-bot"))
    assert stored.token_hash == hashlib.sha256(secret.encode()).hexdigest()
    assert secret not in {getattr(stored, c.key) for c in Token.__table__.columns}

    # The new automation token authenticates (403 on an admin write, not 401).
    denied = sqlite_client.post(
        "/api/goals",
        json={"name": "g2", "description": "d"},
        headers={"Authorization": f"Bearer {secret}"},
    )
    assert denied.status_code == 403


def test_revoked_token_is_401(sqlite_client: TestClient, admin_headers: dict[str, str]) -> None:
    from backend.db.models import utcnow

    with make_session_factory(sqlite_client.app.state.engine)() as session:
        for token in session.scalars(select(Token)):
            token.revoked_at = utcnow()
        session.commit()
    response = sqlite_client.post(
        "/api/goals", json={"name": "g3", "description": "d"}, headers=admin_headers
    )
    assert response.status_code == 401
