"""GET /api/runs/{id}/labels/own on both databases: what a restarted trainer reloads from SQL is
every ok label the run itself stored, and only that."""

import json

from fastapi.testclient import TestClient

from tests.support.api import create_run_row, issue_token
from tests.support.ingest_records import label, post


def test_own_labels_are_the_runs_ok_labels_only(client: TestClient) -> None:
    run_a, headers_a = create_run_row(client)
    run_b, headers_b = create_run_row(client)
    captions = [f"caption {i}" for i in range(1_500)]  # more than one chunk of the stream
    batch = [label(c, float(i % 2)) for i, c in enumerate(captions)] + [label("failed", None)]
    assert post(client, run_a, headers_a, "labels.jsonl:0-1", labels=batch).status_code == 200
    other = [label("run b's", 1.0), label("caption 1", 0.0)]  # caption 1 stays run A's label
    assert post(client, run_b, headers_b, "labels.jsonl:0-1", labels=other).status_code == 200

    response = client.get(f"/api/runs/{run_a}/labels/own", headers=headers_a)
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("application/x-ndjson")
    lines = [json.loads(line) for line in response.text.splitlines()]
    assert {r["caption"]: r["value"] for r in lines} == {
        c: float(i % 2) for i, c in enumerate(captions)
    }
    assert len(lines) == len(captions)
    own_b = client.get(f"/api/runs/{run_b}/labels/own", headers=headers_b).text.splitlines()
    assert [json.loads(line) for line in own_b] == [{"caption": "run b's", "value": 1.0}]
    assert client.get(f"/api/runs/{run_a}/labels/own", headers=headers_b).status_code == 403
    admin = issue_token(client, "admin")  # past the token check, an id out of range is a 422
    assert client.get(f"/api/runs/{2**40}/labels/own", headers=admin).status_code == 422
