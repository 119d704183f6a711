"""Comparing prompt versions: a text diff, and the captions whose labels flipped."""

from fastapi.testclient import TestClient

from tests.support.api import issue_token
from tests.support.caption_rows import add_captions, add_label, label_version


def _edit(client: TestClient, parent_id: int, **fields: str) -> dict:
    response = client.post(
        "/api/prompt-versions",
        json={"parent_id": parent_id, **fields},
        headers=issue_token(client, "admin"),
    )
    assert response.status_code == 201, response.text
    return response.json()


def test_diff_of_an_edited_version_shows_the_changed_line(client: TestClient) -> None:
    parent = client.get(f"/api/prompt-versions/{label_version(client)}").json()
    old_line = next(line for line in parent["template"].splitlines() if "Example 4" in line)
    new_line = old_line.replace("Example 4", "Example four")
    child = _edit(client, parent["id"], template=parent["template"].replace(old_line, new_line))

    response = client.get(
        f"/api/prompt-versions/{child['id']}/diff", params={"against": parent["id"]}
    )
    assert response.status_code == 200, response.text
    diff = response.json()
    assert (diff["version"]["id"], diff["against"]["id"]) == (child["id"], parent["id"])
    assert (diff["same_goal"], diff["same_kind"]) == (True, True)
    assert diff["system_prompt_diff"] == []
    changed = [line for line in diff["template_diff"][2:] if line[:1] in "+-"]
    assert changed == [f"-{old_line}", f"+{new_line}"]

    # Without ``against`` the parent is the base; any two versions may be compared.
    assert client.get(f"/api/prompt-versions/{child['id']}/diff").json() == diff
    other = client.get(
        f"/api/prompt-versions/{child['id']}/diff",
        params={"against": label_version(client, "gold", "pair")},
    ).json()
    assert (other["same_goal"], other["same_kind"]) == (False, False)
    assert other["template_diff"][0].startswith("--- template")


def test_diff_errors_name_the_field(client: TestClient) -> None:
    version = label_version(client)
    missing = client.get(f"/api/prompt-versions/{version}/diff", params={"against": 999999})
    assert missing.status_code == 404
    assert missing.json()["detail"][0]["loc"] == ["query", "against"]
    orphan = client.get(f"/api/prompt-versions/{version}/diff")  # a seeded v1 has no parent
    assert orphan.status_code == 422
    assert orphan.json()["detail"][0]["loc"] == ["query", "against"]
    assert client.get("/api/prompt-versions/999999/diff", params={"against": 1}).status_code == 404


def test_changed_labels_lists_exactly_the_flipped_captions(client: TestClient) -> None:
    old = label_version(client)
    new = _edit(client, old, note="v2")["id"]
    texts = ["flip up", "flip down", "same", "now fails", "soft same", "only old", "other model"]
    ids = add_captions(client, {text: 10 - i for i, text in enumerate(texts)})
    for text, before, after in [
        ("flip up", 0.0, 1.0),
        ("flip down", 1.0, 0.0),
        ("same", 1.0, 1.0),
        ("now fails", 1.0, None),
        ("soft same", 0.6, 0.9),
    ]:
        add_label(client, ids[text], old, before)
        add_label(client, ids[text], new, after)
    add_label(client, ids["only old"], old, 1.0)
    # Labels are paired by model: a different model's label is no flip.
    add_label(client, ids["other model"], old, 1.0, model="model-a")
    add_label(client, ids["other model"], new, 0.0, model="model-b")
    add_label(client, ids["flip up"], old, 1.0, model="model-a")
    add_label(client, ids["flip up"], new, 0.0, model="model-a")

    url = f"/api/prompt-versions/{new}/changed-labels"
    page = client.get(url, params={"against": old}).json()
    assert page["next_cursor"] is None
    assert [item["text"] for item in page["items"]] == ["flip up", "flip down", "now fails"]
    flip_up = page["items"][0]
    changes = [(c["model"], c["against_label"]["value"], c["label"]["value"])
               for c in flip_up["changes"]]  # fmt: skip
    assert changes == [("model-a", 1.0, 0.0), ("test-model", 0.0, 1.0)]
    assert flip_up["changes"][1]["label"]["prompt_version_id"] == new

    scoped = client.get(url, params={"against": old, "model": "model-a"}).json()
    assert [item["text"] for item in scoped["items"]] == ["flip up"]

    first = client.get(url, params={"against": old, "limit": 2}).json()
    rest = client.get(url, params={"against": old, "cursor": first["next_cursor"]}).json()
    assert [i["text"] for i in first["items"] + rest["items"]] == [
        "flip up",
        "flip down",
        "now fails",
    ]

    missing = client.get(url, params={"against": 999999})
    assert missing.status_code == 404
    assert missing.json()["detail"][0]["loc"] == ["query", "against"]
    assert client.get(url).status_code == 422
