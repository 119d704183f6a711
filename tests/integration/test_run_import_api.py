"""POST /api/runs/import refuses what it cannot store at the field at fault and leaves nothing
behind; a prompt text no version has becomes a new version, not the launch default."""

from pathlib import Path

from fastapi.testclient import TestClient

from tests.support.api import issue_token
from trainer.annotator.prompts import PromptSpec

RUN = {"task": "score", "method": "retrieval", "seeds": [1], "steps": 5000, "label_source": "llm"}


def _runs(client: TestClient, headers: dict[str, str]) -> int:
    return len(client.get("/api/runs", headers=headers).json()["items"])


def test_bad_imports_are_refused_at_their_field(client: TestClient, tmp_path: Path) -> None:
    admin = issue_token(client, "admin")
    before = _runs(client, admin)
    for body, field in (
        ({"run": {**RUN, "task": "chess"}, "status": "succeeded"}, "task"),
        ({"run": {**RUN, "seeds": [1, 2]}, "status": "succeeded"}, "run.seeds"),
        ({"run": RUN, "status": "exploded"}, "status"),
        ({"run": RUN, "status": "failed", "exit_code": -(2**37)}, "exit_code"),  # no SQL INTEGER
        ({"run": RUN, "status": "succeeded", "path": str(tmp_path)}, "path"),
        ({"run": {**RUN, "goal": "nosuchgoal"}, "status": "succeeded",
          "prompt": {"system_prompt": "", "template": "Is {caption} good?"}}, "prompt.goal"),
    ):  # fmt: skip
        response = client.post("/api/runs/import", json=body, headers=admin)
        assert response.status_code in (404, 422), (field, response.text)
        assert response.json()["detail"][0]["loc"][-1] == field, (field, response.text)
    automation = issue_token(client, "automation")
    body = {"run": RUN, "status": "succeeded", "path": str(tmp_path)}
    assert client.post("/api/runs/import", json=body, headers=automation).status_code == 403
    assert _runs(client, admin) == before


def test_records_only_import_with_a_new_prompt_text(client: TestClient) -> None:
    admin = issue_token(client, "automation")
    shipped = PromptSpec.shipped("default", "label")
    edited = {"system_prompt": shipped.system_prompt, "template": shipped.template + "\nBe brief."}
    body = {"run": RUN, "status": "failed", "exit_code": 1, "prompt": edited}
    response = client.post("/api/runs/import", json=body, headers=admin)
    assert response.status_code == 201, response.text
    imported = response.json()
    assert imported["files"] == "none" and imported["prompt_version_created"]
    assert imported["run"]["status"] == "failed" and imported["token"].startswith("oni_")
    version = imported["run"]["prompt_version_id"]
    # The launch default stays the production version; the same text again matches, adds none.
    versions = client.get("/api/prompt-versions", params={"goal": "default"}).json()
    (added,) = [v for v in versions if v["id"] == version]
    assert not added["production"] and added["template"] == edited["template"]
    again = client.post("/api/runs/import", json=body, headers=admin).json()
    assert not again["prompt_version_created"] and again["run"]["prompt_version_id"] == version
