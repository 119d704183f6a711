"""Tokens can be listed and revoked, over the API (admin) and the CLI; a revoked token is
refused on its very next request, and listing never shows a secret."""

import subprocess
import sys
from pathlib import Path

from fastapi.testclient import TestClient

from tests.support.api import create_run_row, issue_token

ROOT = Path(__file__).resolve().parents[2]


def test_list_and_revoke_over_the_api(sqlite_client: TestClient) -> None:
    client = sqlite_client
    admin = issue_token(client, "admin")
    made = client.post("/api/tokens", json={"name": "ci-bot", "role": "automation"}, headers=admin)
    bot_id, secret = made.json()["id"], made.json()["token"]
    bot = {"Authorization": f"Bearer {secret}"}
    create_run_row(client)  # its run token is listed only when asked for

    listed = client.get("/api/tokens", headers=admin)
    assert listed.status_code == 200, listed.text
    assert [(t["name"], t["role"]) for t in listed.json()] == [
        ("ci-bot", "automation"), ("test-admin", "admin"),
    ]  # fmt: skip
    assert secret not in listed.text and "token_hash" not in listed.text
    with_runs = client.get("/api/tokens", params={"runs": True}, headers=admin).json()
    assert {t["role"] for t in with_runs} == {"admin", "automation", "run"}
    assert client.get("/api/tokens", headers=bot).status_code == 403
    assert client.get("/api/tokens").status_code == 401

    assert client.patch("/api/runs/1", json={"note": "n"}, headers=bot).status_code == 200
    revoked = client.delete(f"/api/tokens/{bot_id}", headers=admin)
    assert revoked.status_code == 200 and revoked.json()["revoked_at"] is not None
    assert client.patch("/api/runs/1", json={"note": "x"}, headers=bot).status_code == 401
    again = client.delete(f"/api/tokens/{bot_id}", headers=admin).json()
    assert again["revoked_at"] == revoked.json()["revoked_at"]  # the first revocation stands
    assert client.delete("/api/tokens/999", headers=admin).status_code == 404
    assert client.delete(f"/api/tokens/{bot_id}", headers=bot).status_code == 401


def test_list_and_revoke_from_the_cli(tmp_path: Path) -> None:
    env = {"ONI_DATA_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}

    def oni(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "backend.cli", *args], cwd=ROOT, env=env, text=True,
            capture_output=True, timeout=120,
        )  # fmt: skip

    secret = oni("token", "create", "--role", "automation", "--name", "nightly").stdout.strip()
    assert secret.startswith("oni_")
    listed = oni("token", "list")
    assert listed.returncode == 0 and "nightly" in listed.stdout and secret not in listed.stdout
    line = next(row for row in listed.stdout.splitlines() if row.endswith("nightly"))
    token_id = line.split()[0]
    assert line.split()[-2] == "-"  # not revoked
    revoked = oni("token", "revoke", token_id)
    assert revoked.returncode == 0 and f"token {token_id} (nightly)" in revoked.stdout
    line = next(row for row in oni("token", "list").stdout.splitlines() if row.endswith("nightly"))
    assert line.split()[-2] != "-"
    missing = oni("token", "revoke", "4242")
    assert missing.returncode == 2 and "token 4242 does not exist" in missing.stderr
    assert oni("--version").stdout.startswith("oni ")
