"""A run's files: listed and downloaded with a token, the run token never among them, nothing
outside the run directory reachable, and the TensorBoard line to open its summaries."""

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.services.errors import FieldError
from backend.services.run_files import run_file
from tests.support.api import create_run_row, issue_token

CHECKPOINT = "train/run/checkpoint_p0/checkpoint_000000001_256.pth"


def _run_dir(tmp_path: Path) -> Path:
    run_dir = tmp_path / "runs" / "7"
    (run_dir / "train" / "run" / "checkpoint_p0").mkdir(parents=True)
    (run_dir / "train" / "run" / ".summary" / "0").mkdir(parents=True)
    (run_dir / "run-token").write_text("oni_secret")
    (run_dir / "train.log").write_text("[oni] steps 10/20\n")
    (run_dir / "train" / "metrics.jsonl").write_text('{"kind": "summary"}\n')
    (run_dir / "train" / "run" / "config.json").write_text("{}")
    (run_dir / "train" / "run" / "checkpoint_p0" / "checkpoint_000000001_256.pth").write_bytes(
        b"\0" * 300
    )
    (run_dir / "train" / "run" / ".summary" / "0" / "events.out.tfevents.1.vm").write_bytes(b"tb")
    (tmp_path / "outside.txt").write_text("not the run's")
    return run_dir


def test_list_and_download_a_runs_files(client: TestClient, tmp_path: Path) -> None:
    run_dir = _run_dir(tmp_path)
    run_id, run_headers = create_run_row(client, run_dir=str(run_dir))
    headers = issue_token(client, "automation")
    assert client.get(f"/api/runs/{run_id}/files").status_code == 401
    listed = client.get(f"/api/runs/{run_id}/files", headers=headers)
    assert listed.status_code == 200, listed.text
    body = listed.json()
    assert (
        body["run_dir"] == str(run_dir) and body["tensorboard"] == f"tensorboard --logdir {run_dir}"
    )
    kinds = {f["path"]: f["kind"] for f in body["files"]}
    assert kinds == {
        "train.log": "log", "train/metrics.jsonl": "records", "train/run/config.json": "config",
        "train/run/checkpoint_p0/checkpoint_000000001_256.pth": "checkpoint",
        "train/run/.summary/0/events.out.tfevents.1.vm": "tensorboard",
    }  # fmt: skip
    assert "oni_secret" not in listed.text and not body["truncated"]
    sizes = {f["path"]: f["size"] for f in body["files"]}
    assert sizes["train/run/checkpoint_p0/checkpoint_000000001_256.pth"] == 300

    got = client.get(f"/api/runs/{run_id}/files/train.log", headers=headers)
    assert got.status_code == 200 and got.text == "[oni] steps 10/20\n"
    assert 'filename="train.log"' in got.headers["content-disposition"]
    checkpoint = "train/run/checkpoint_p0/checkpoint_000000001_256.pth"
    assert (
        client.get(f"/api/runs/{run_id}/files/{checkpoint}", headers=headers).content == b"\0" * 300
    )
    assert client.get(f"/api/runs/{run_id}/files/train.log").status_code == 401
    # A run's own token reports into it; it does not read files.
    assert client.get(f"/api/runs/{run_id}/files/train.log", headers=run_headers).status_code == 403

    # Over HTTP, a ../ path is normalised by the client or refused by run_file: never served.
    for hidden in ("run-token", "missing.pth", "train", "../../outside.txt", "%2e%2e/outside.txt"):
        response = client.get(f"/api/runs/{run_id}/files/{hidden}", headers=headers)
        assert response.status_code in (404, 422), (hidden, response.status_code)
        assert "oni_secret" not in response.text and "not the run's" not in response.text
    for outside in ("../../outside.txt", "/etc/passwd", "train/../../../outside.txt"):
        with pytest.raises(FieldError) as refused:
            run_file(run_dir, outside)
        assert (refused.value.field, refused.value.status) == ("path", 422)
    with pytest.raises(FieldError) as hidden_file:
        run_file(run_dir, "train/../run-token")
    assert hidden_file.value.status == 404
    assert client.get("/api/runs/999/files", headers=headers).status_code == 404


def test_a_run_without_a_directory_lists_nothing(client: TestClient) -> None:
    run_id, _headers = create_run_row(client)
    headers = issue_token(client, "automation")
    body = client.get(f"/api/runs/{run_id}/files", headers=headers).json()
    assert (body["files"], body["tensorboard"]) == ([], None)
