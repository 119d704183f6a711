"""Resuming a run: from its newest checkpoint, or refused with the reason when it trained but left
none (a restart from step 0 would mix two attempts' steps into one series)."""

from pathlib import Path

from fastapi.testclient import TestClient
from sqlalchemy import insert

from backend.db.models import Metric, Run
from backend.db.session import make_session_factory
from tests.support.api import create_run_row


def _automation(client: TestClient) -> dict[str, str]:
    from backend.services.tokens import create_token

    with make_session_factory(client.app.state.engine)() as session:
        _token, secret = create_token(session, "ci", "automation")
        session.commit()
    return {"Authorization": f"Bearer {secret}"}


def _run(client: TestClient, tmp_path: Path, env_steps: int, points: int = 0) -> int:
    return _run_with_token(client, tmp_path, env_steps, points)[0]


def _run_with_token(
    client: TestClient, tmp_path: Path, env_steps: int, points: int = 0
) -> tuple[int, dict[str, str]]:
    """A cancelled run row with ``points`` reward points at steps 0, 100, ..., and its token."""
    run_dir = tmp_path / "run"
    run_id, token = create_run_row(
        client, status="cancelled", env_steps=env_steps, run_dir=str(run_dir),
        config={"save_every_sec": 120},
    )  # fmt: skip
    if points:
        rows = [{"run_id": run_id, "key": "reward", "env_step": 100 * i, "wall_time": float(i),
                 "value": 1.0} for i in range(points)]  # fmt: skip
        with make_session_factory(client.app.state.engine)() as session:
            session.execute(insert(Metric), rows)
            session.commit()
    return run_id, token


def _checkpoint(tmp_path: Path, name: str) -> None:
    folder = tmp_path / "run" / "train" / "run" / "checkpoint_p0"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(b"")


def test_a_run_that_trained_without_a_checkpoint_is_refused_with_the_reason(
    client: TestClient, tmp_path: Path
) -> None:
    headers = _automation(client)
    run_id = _run(client, tmp_path, env_steps=6400, points=5)
    response = client.post(f"/api/runs/{run_id}/resume", headers=headers)
    assert response.status_code == 409, response.text
    (error,) = response.json()["detail"]
    assert error["loc"] == ["body", "run_id"]
    assert "no checkpoint" in error["msg"] and "6,400 env steps" in error["msg"]
    assert "every 120 s" in error["msg"] and "launch a new run" in error["msg"]
    with make_session_factory(client.app.state.engine)() as session:
        run = session.get(Run, run_id)
        assert run.status == "cancelled"  # nothing changed
    kinds = [e["kind"] for e in client.get(f"/api/runs/{run_id}/events").json()]
    assert kinds == []


def test_points_without_env_steps_also_count_as_trained(client: TestClient, tmp_path: Path) -> None:
    run_id = _run(client, tmp_path, env_steps=0, points=3)
    response = client.post(f"/api/runs/{run_id}/resume", headers=_automation(client))
    assert response.status_code == 409


def test_resume_from_the_newest_checkpoint_names_its_step(
    client: TestClient, tmp_path: Path
) -> None:
    run_id = _run(client, tmp_path, env_steps=9000, points=5)
    _checkpoint(tmp_path, "checkpoint_000000012_4096.pth")
    _checkpoint(tmp_path, "checkpoint_000000020_8192.pth")
    _checkpoint(tmp_path, "best_000000020_8192_reward_1.2.pth")  # not a checkpoint_*_*.pth
    response = client.post(f"/api/runs/{run_id}/resume", headers=_automation(client))
    assert response.status_code == 200, response.text
    assert response.json()["status"] == "queued"
    event = client.get(f"/api/runs/{run_id}/events").json()[-1]
    assert event["message"] == (
        "resumed: continues from its checkpoint at 8,192 env steps; its new points up to 9,000 "
        "env steps, where the stopped attempt's points are kept, are not stored"
    )
    assert event["payload"]["checkpoint_step"] == 8192


def test_a_resumed_run_stores_each_step_from_one_attempt(
    client: TestClient, tmp_path: Path
) -> None:
    # The stopped attempt reported steps 0..400 and 9,000; its checkpoint is at 8,192.
    run_id, token = _run_with_token(client, tmp_path, env_steps=9000, points=5)
    _checkpoint(tmp_path, "checkpoint_000000020_8192.pth")
    assert client.post(f"/api/runs/{run_id}/resume", headers=_automation(client)).status_code == 200
    with make_session_factory(client.app.state.engine)() as session:
        run = session.get(Run, run_id)
        run.status = "starting"  # the supervisor started it again
        session.commit()
    # The new attempt trains 8,192.. again: its points up to 9,000 are the old attempt's steps.
    batch = {"batch_id": "attempt-2", "metrics": [
        {"key": "reward", "env_step": step, "wall_time": 100.0, "value": 2.0}
        for step in (8192, 8500, 9000, 9001, 9500)
    ]}  # fmt: skip
    response = client.post(f"/api/runs/{run_id}/ingest", json=batch, headers=token)
    assert response.status_code == 200, response.text
    (series,) = client.get(f"/api/runs/{run_id}/metrics", params={"key": "reward"}).json()["series"]
    assert series["env_step"] == [0, 100, 200, 300, 400, 9001, 9500]
    assert series["value"] == [1.0] * 5 + [2.0, 2.0]
    body = client.get(f"/api/runs/{run_id}").json()
    assert body["env_steps"] == 9500 and body["status"] == "running"


def test_a_run_that_never_trained_starts_from_zero(client: TestClient, tmp_path: Path) -> None:
    run_id = _run(client, tmp_path, env_steps=0)
    response = client.post(f"/api/runs/{run_id}/resume", headers=_automation(client))
    assert response.status_code == 200, response.text
    event = client.get(f"/api/runs/{run_id}/events").json()[-1]
    assert event["message"] == "resumed: starts from step 0 (it had not trained yet)"
