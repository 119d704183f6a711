"""The SSE streams on SQLite and PostgreSQL: ids on every message, and a stream resumed from any
message's id (Last-Event-ID) sends exactly what came after it."""

import json
from datetime import UTC, datetime
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select, update

from backend.api import stream
from backend.db.models import Event, Metric, Run, RunGroup
from backend.db.session import make_session_factory
from backend.services import live
from tests.support.api import create_run_row, issue_token
from tests.support.ingest_records import label, post


@pytest.fixture(autouse=True)
def fast_polls(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stream, "POLL_S", 0.01)
    monkeypatch.setattr(stream, "MAX_POINTS_PER_MESSAGE", 4)  # a backlog spans messages


def messages(client: TestClient, path: str, **headers: str) -> list[dict[str, Any]]:
    """The stream's messages until it ends: {event, id, data}."""
    response = client.get(path, headers=headers)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/event-stream")
    out = []
    for block in response.text.split("\n\n"):
        fields = dict(
            line.split(": ", 1) for line in block.splitlines() if not line.startswith(":")
        )
        if "event" in fields:
            out.append({**fields, "data": json.loads(fields["data"])})
    return out


def set_status(client: TestClient, run_id: int, status: str) -> None:
    with make_session_factory(client.app.state.engine)() as session:
        session.execute(update(Run).where(Run.id == run_id).values(status=status))
        session.commit()


def points_of(sent: list[dict[str, Any]]) -> list[tuple[str, int, float]]:
    return [
        (p["key"], p["env_step"], p["value"])
        for m in sent if m["event"] == "metrics" for p in m["data"]
    ]  # fmt: skip


def test_run_stream_resumes_after_any_message(client: TestClient) -> None:
    run_id, headers = create_run_row(client, status="running")
    # Two episodes at the same env step: a resume must neither drop nor repeat either.
    points = [
        {"key": "reward", "env_step": step, "wall_time": float(i), "value": float(i)}
        for i, step in enumerate([10, 20, 20, 30, 40, 50, 60, 70, 80, 90])
    ]
    body = {"metrics": points, "labels": [label("You see here a scroll.", 1.0)],
            "events": [{"kind": "note", "message": "hello", "payload": {}}]}  # fmt: skip
    # Before the stream: a fresh stream starts at "now", so take the cursor from the start.
    assert post(client, run_id, headers, "b:0-1", **body).status_code == 200
    set_status(client, run_id, "succeeded")

    everything = messages(client, f"/api/runs/{run_id}/stream", **{"Last-Event-ID": "m0-l0-e0"})
    expected = [("reward", p["env_step"], p["value"]) for p in points]
    assert points_of(everything) == expected
    assert [m["event"] for m in everything].count("metrics") == 3  # 4 + 4 + 2 points
    assert everything[-1]["event"] == "status"  # last, after every row written before it
    assert everything[-1]["data"]["status"] == "succeeded"
    assert all(stream.RUN_CURSOR.fullmatch(m["id"]) for m in everything)
    for i, message in enumerate(everything):
        rest = messages(client, f"/api/runs/{run_id}/stream", **{"Last-Event-ID": message["id"]})
        assert points_of(rest) == points_of(everything[i + 1 :])
        assert rest[-1]["event"] == "status"  # the run's current status, always
        sent_events = [e["message"] for m in rest if m["event"] == "events" for e in m["data"]]
        assert sent_events == [
            e["message"] for m in everything[i + 1 :] if m["event"] == "events" for e in m["data"]
        ]


def test_a_fresh_stream_starts_now_with_the_counts_stored_until_then(client: TestClient) -> None:
    run_id, headers = create_run_row(client, status="running")
    points = [{"key": k, "env_step": s, "wall_time": 1.0, "value": 1.0}
              for s in range(5) for k in ("reward", "fps")] + [
        {"key": "reward", "env_step": 9, "wall_time": 2.0, "value": 2.0}]  # fmt: skip
    assert post(client, run_id, headers, "m:0-1", metrics=points).status_code == 200
    with make_session_factory(client.app.state.engine)() as session:
        session.add(Event(run_id=run_id, kind="old", message="before"))
        session.commit()
    set_status(client, run_id, "succeeded")
    sent = messages(client, f"/api/runs/{run_id}/stream")
    # History is the REST API's: the stream says where it starts, then the run's status.
    assert [m["event"] for m in sent] == ["position", "status"]
    assert sent[0]["data"] == {"counts": {"reward": 6, "fps": 5}}
    assert sent[0]["id"] == sent[1]["id"]
    newest = int(stream.RUN_CURSOR.fullmatch(sent[0]["id"])[1])
    with make_session_factory(client.app.state.engine)() as session:
        assert newest == session.scalar(select(func.max(Metric.id)))
    empty, _ = create_run_row(client, status="failed")
    sent = messages(client, f"/api/runs/{empty}/stream")
    assert sent[0]["data"] == {"counts": {}} and sent[0]["id"].startswith("m0-l0-")


def test_refusals(client: TestClient) -> None:
    run_id, _ = create_run_row(client, status="succeeded")
    assert client.get("/api/runs/99999/stream").status_code == 404
    bad = client.get(f"/api/runs/{run_id}/stream", headers={"Last-Event-ID": "yesterday"})
    assert bad.status_code == 422 and bad.json()["detail"][0]["loc"] == ["header", "last-event-id"]
    bad = client.get("/api/stream/runs", headers={"Last-Event-ID": "m1-l2-e3"})
    assert bad.status_code == 422 and bad.json()["detail"][0]["loc"] == ["header", "last-event-id"]


def test_run_list_stream_resumes_with_the_runs_changed_since(client: TestClient) -> None:
    a, _ = create_run_row(client, status="running")
    b, _ = create_run_row(client, status="queued")
    factory = client.app.state.session_factory
    with factory() as session:
        before = live.utc(session.get(Run, a).updated_at)
    seen = stream._baseline(factory, None)
    newest: list[datetime | None] = [None]
    with factory() as session:
        assert stream._run_list_updates(session, seen, newest)[0] == []  # nothing new
    set_status(client, b, "running")
    with factory() as session:
        sent, done, _ = stream._run_list_updates(session, seen, newest)
    assert not done and [r["id"] for r in sent[0].data] == [b]
    since = datetime.fromisoformat(sent[0].id)
    assert since.tzinfo is not None and since >= before.astimezone(UTC)
    # A client resuming from that id already has b as sent; a is older than it.
    resumed = stream._baseline(factory, since)
    assert a in resumed and b not in resumed  # b's own update is at ``since``: sent again


def test_run_list_stream_sends_the_runs_of_an_edited_group(client: TestClient) -> None:
    """A run's row shows its seed group's tags: a group edit reaches an open run list."""
    factory = client.app.state.session_factory
    with factory() as session:
        group = RunGroup(name="sweep")
        session.add(group)
        session.commit()
        group_id = group.id
    seeds = [create_run_row(client, status="running", group_id=group_id, seed=s)[0] for s in (1, 2)]
    loner, _ = create_run_row(client, status="running")
    seen = stream._baseline(factory, None)
    newest: list[datetime | None] = [None]
    headers = issue_token(client, "automation")
    patched = client.patch(f"/api/groups/{group_id}", json={"tags": ["ablation"]}, headers=headers)
    assert patched.status_code == 200, patched.text
    with factory() as session:
        sent, _, _ = stream._run_list_updates(session, seen, newest)
    assert [(r["id"], r["group_tags"]) for r in sent[0].data] == [(s, ["ablation"]) for s in seeds]
    # A client resuming from that message's id has the edit; one from before it gets it again.
    assert set(seeds).isdisjoint(stream._baseline(factory, datetime.fromisoformat(sent[0].id)))
    with factory() as session:
        assert stream._run_list_updates(session, seen, newest)[0] == []
