"""The trainer endpoints (ingest, overrides, warm start) on SQLite and PostgreSQL."""

import json
from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select, text

from backend.api import ingest as ingest_api
from backend.db.models import (
    Caption,
    CaptionStat,
    Event,
    IngestBatch,
    Label,
    Metric,
    PairLabel,
    Run,
)
from backend.db.session import make_session_factory
from tests.support.api import create_run_row, issue_token
from tests.support.caption_rows import label_version, override_caption
from tests.support.ingest_records import label, pair, post

GOLD, WALL = "You find 5 gold pieces.", "It's a wall."
TABLES = (Metric, Label, PairLabel, Caption, CaptionStat, Event, IngestBatch)


def counts(client: TestClient) -> dict[str, int]:
    with make_session_factory(client.app.state.engine)() as session:
        return {
            t.__tablename__: session.scalar(select(func.count()).select_from(t)) for t in TABLES
        }


def rows(client: TestClient, query: Any) -> list[Any]:
    with make_session_factory(client.app.state.engine)() as session:
        return list(session.execute(query))


def test_a_batch_posted_twice_lands_once_and_moves_the_run_to_running(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    body = {
        "metrics": [
            {"key": "reward", "env_step": 100, "wall_time": 1.0, "value": 0.5},
            {"key": "fps", "env_step": 250, "wall_time": 2.0, "value": 900.0},
        ],
        "labels": [label(GOLD, 1.0), label(WALL, 0.0)],
        "caption_counts": {GOLD: 3, WALL: 7},
        "events": [{"kind": "trainer_started", "message": "hello", "payload": {"pid": 1}}],
    }
    first = post(client, run_id, headers, "metrics.jsonl:0-100", **body)
    assert first.status_code == 200, first.text
    assert first.json() == {"batch_id": "metrics.jsonl:0-100", "applied": True, "rows": 7}
    after_first = counts(client)
    again = post(client, run_id, headers, "metrics.jsonl:0-100", **body)
    assert again.status_code == 200, again.text
    assert again.json() == {"batch_id": "metrics.jsonl:0-100", "applied": False, "rows": 7}
    assert counts(client) == after_first
    assert after_first["metrics"] == 2 and after_first["labels"] == 2
    ((status, env_steps),) = rows(client, select(Run.status, Run.env_steps).where(Run.id == run_id))
    assert (status, env_steps) == ("running", 250)
    ((latency, raw),) = rows(
        client,
        select(Label.latency_ms, Label.raw_response).join(Caption).where(Caption.text == GOLD),
    )
    assert latency == pytest.approx(250.0) and "FOO" in raw


def test_a_batch_with_one_bad_record_writes_nothing(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    before = counts(client)
    other_version = label_version(client, "gold")
    cases = [
        (label(WALL, 2.0), ["body", "labels", 1, "value"]),
        (label(WALL, 1.0, prompt_version_id=other_version),
         ["body", "labels", 1, "prompt_version_id"]),
        (label(WALL, 1.0, run_id=run_id + 1), ["body", "labels", 1, "run_id"]),
        (label(WALL, 1.0, model="m" * 300), ["body", "labels", 1, "model"]),
    ]  # fmt: skip
    for bad, loc in cases:
        response = post(
            client, run_id, headers, "labels.jsonl:0-10",
            metrics=[{"key": "reward", "env_step": 1, "wall_time": 1.0, "value": 1.0}],
            labels=[label(GOLD), bad], caption_counts={GOLD: 1},
        )  # fmt: skip
        assert response.status_code == 422, response.text
        assert any(error["loc"] == loc for error in response.json()["detail"]), response.text
        assert counts(client) == before
    nan = client.post(
        f"/api/runs/{run_id}/ingest",
        content='{"batch_id": "m:0-1", "metrics": [{"key": "k", "env_step": 1, "wall_time": 1,'
        ' "value": NaN}]}',
        headers={**headers, "Content-Type": "application/json"},
    )
    assert nan.status_code == 422 and nan.json()["detail"][0]["loc"][-1] == "value"
    # A pair prompt's run takes pair labels only.
    pair_run, pair_headers = create_run_row(
        client, prompt_version_id=label_version(client, "default", "pair")
    )
    response = post(client, pair_run, pair_headers, "labels.jsonl:0-1", labels=[label(GOLD)])
    assert response.status_code == 422 and response.json()["detail"][0]["loc"][-1] == "kind"
    assert post(client, pair_run, pair_headers, "l:0-1", pair_labels=[pair(GOLD, WALL)]).json()[
        "applied"
    ]


def test_body_bounds(client: TestClient, monkeypatch: pytest.MonkeyPatch) -> None:
    run_id, headers = create_run_row(client)
    too_many = [{"key": "k", "env_step": i, "wall_time": 1.0, "value": 1.0} for i in range(50_001)]
    response = post(client, run_id, headers, "m:0-1", metrics=too_many)
    assert response.status_code == 422 and response.json()["detail"][0]["loc"] == [
        "body",
        "metrics",
    ]
    monkeypatch.setattr(ingest_api, "MAX_BODY_BYTES", 1_000)
    big = post(client, run_id, headers, "m:0-1", labels=[label(GOLD, raw="x" * 2_000)])
    assert big.status_code == 413
    assert counts(client)["ingest_batches"] == 0


def test_caption_counts_add_up_per_run_and_over_all_runs(client: TestClient) -> None:
    first, first_headers = create_run_row(client)
    second, second_headers = create_run_row(client)
    post(client, first, first_headers, "captions.jsonl:0-10", caption_counts={GOLD: 2, WALL: 5})
    post(client, first, first_headers, "captions.jsonl:10-20", caption_counts={GOLD: 3})
    post(client, second, second_headers, "captions.jsonl:0-10", caption_counts={GOLD: 10})
    per_run = rows(
        client,
        select(CaptionStat.run_id, Caption.text, CaptionStat.count)
        .join(Caption)
        .order_by(CaptionStat.run_id, Caption.text),
    )
    assert [tuple(r) for r in per_run] == [(first, WALL, 5), (first, GOLD, 5), (second, GOLD, 10)]
    seen = dict(rows(client, select(Caption.text, Caption.seen)))
    assert seen == {GOLD: 15, WALL: 5}


def test_an_ok_answer_upgrades_a_parse_failure_and_nothing_else_replaces_a_label(
    client: TestClient,
) -> None:
    run_id, headers = create_run_row(client)
    post(client, run_id, headers, "l:0-1", labels=[label(GOLD, None), label(WALL, 0.0)])
    post(client, run_id, headers, "l:1-2", labels=[label(GOLD, 1.0), label(WALL, None)])
    post(client, run_id, headers, "l:2-3", labels=[label(GOLD, 0.0)])  # a second ok: keep the first
    stored = {
        text: (value, status)
        for text, value, status in rows(
            client, select(Caption.text, Label.value, Label.parse_status).join(Caption)
        )
    }
    assert stored == {GOLD: (1.0, "ok"), WALL: (0.0, "ok")}
    # Another model's answer is another label; a rejected request is counted, not stored.
    response = post(
        client, run_id, headers, "l:3-4",
        labels=[label(GOLD, 0.0, model="other"), label(WALL, None, status="rejected")],
    )  # fmt: skip
    assert response.json()["rows"] == 1
    assert counts(client)["labels"] == 3


def test_a_caption_counts_as_labelled_from_its_first_ok_answer(client: TestClient) -> None:
    """captions.labelled, which the browser's "unlabelled" filter reads: set by the batch that
    stores a caption's first ok label, whatever came before (counts, parse failures)."""
    run_id, headers = create_run_row(client)
    blank = "You hear nothing."

    def unlabelled() -> list[str]:
        response = client.get("/api/captions", params={"label": "unlabelled", "sort": "text"})
        assert response.status_code == 200, response.text
        return [item["text"] for item in response.json()["items"]]

    post(client, run_id, headers, "c:0-1", caption_counts={GOLD: 2, WALL: 1, blank: 4})
    post(client, run_id, headers, "l:0-1", labels=[label(GOLD, None), label(WALL, None)])
    assert unlabelled() == [WALL, GOLD, blank]
    post(client, run_id, headers, "l:1-2", labels=[label(GOLD, 1.0)], caption_counts={WALL: 1})
    post(client, run_id, headers, "l:2-3", labels=[label(WALL, 0.0), label("You see a newt.", 1.0)])
    assert unlabelled() == [blank]
    post(client, run_id, headers, "c:1-2", caption_counts={GOLD: 1, WALL: 1})  # counts keep it
    assert unlabelled() == [blank]
    flags = dict(rows(client, select(Caption.text, Caption.labelled)))
    assert flags == {GOLD: True, WALL: True, blank: False, "You see a newt.": True}


def test_tokens_are_scoped_to_their_run(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    other_id, other_headers = create_run_row(client)
    body = {"caption_counts": {GOLD: 1}}
    assert post(client, run_id, other_headers, "c:0-1", **body).status_code == 403
    assert post(client, run_id, {}, "c:0-1", **body).status_code == 401
    bogus = {"Authorization": "Bearer oni_not-a-token"}
    assert post(client, run_id, bogus, "c:0-1", **body).status_code == 401
    automation = issue_token(client, "automation")
    assert post(client, run_id, automation, "c:0-1", **body).status_code == 403
    for path in ("overrides", "warm-start"):
        assert client.get(f"/api/runs/{run_id}/{path}", headers=other_headers).status_code == 403
        assert client.get(f"/api/runs/{run_id}/{path}").status_code == 401
    assert counts(client)["ingest_batches"] == 0
    admin = issue_token(client, "admin")
    assert post(client, run_id, admin, "c:0-1", **body).json()["applied"]
    assert post(client, 10_000, admin, "c:0-1", **body).status_code == 404
    assert post(client, other_id, other_headers, "c:0-1", **body).json()["applied"]


def test_warm_start_streams_the_run_prompt_version_and_model_with_overrides(
    client: TestClient,
) -> None:
    default, gold = label_version(client, "default"), label_version(client, "gold")
    earlier, earlier_headers = create_run_row(client, prompt_version_id=default)
    captions = [f"caption {i}" for i in range(2_500)]  # more than one fetch of the stream
    post(
        client, earlier, earlier_headers, "l:0-1",
        labels=[label(c, float(i % 2)) for i, c in enumerate(captions)]
        + [label(GOLD, 1.0), label(WALL, None), label("other model", 1.0, model="other")],
    )  # fmt: skip
    gold_run, gold_headers = create_run_row(client, prompt_version_id=gold)
    post(client, gold_run, gold_headers, "l:0-1", labels=[label("gold prompt only", 1.0)])
    override_caption(client, GOLD, default, 0.5)
    override_caption(client, GOLD, default, 0.0)  # the newest wins
    override_caption(client, "caption 1", gold, 0.0)  # another prompt version's: ignored

    run_id, headers = create_run_row(client, prompt_version_id=default, warm_start=True)
    response = client.get(f"/api/runs/{run_id}/warm-start", headers=headers)
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("application/x-ndjson")
    streamed = dict((r["caption"], r["value"]) for r in map(json.loads, response.text.splitlines()))
    expected = {c: float(i % 2) for i, c in enumerate(captions)} | {GOLD: 0.0}
    assert streamed == expected
    no_model, no_model_headers = create_run_row(client, llm_model="never-used")
    assert client.get(f"/api/runs/{no_model}/warm-start", headers=no_model_headers).text == ""


def test_overrides_after_cursor(client: TestClient) -> None:
    default, gold = label_version(client, "default"), label_version(client, "gold")
    run_id, headers = create_run_row(client, prompt_version_id=default)
    post(client, run_id, headers, "c:0-1", caption_counts={GOLD: 1, WALL: 1})
    # Made before the run was created: a run without warm start does not see it.
    override_caption(client, WALL, default, 1.0, created_at=datetime.now(UTC) - timedelta(days=1))
    first = override_caption(client, GOLD, default, 1.0)
    override_caption(client, WALL, gold, 1.0)
    second = override_caption(client, WALL, default, 0.25)

    def get(after: int, **params: Any) -> list[dict[str, Any]]:
        response = client.get(
            f"/api/runs/{run_id}/overrides", params={"after": after, **params}, headers=headers
        )
        assert response.status_code == 200, response.text
        return response.json()

    assert get(0) == [
        {"id": first, "caption": GOLD, "value": 1.0},
        {"id": second, "caption": WALL, "value": 0.25},
    ]
    assert [o["id"] for o in get(first)] == [second]
    assert get(second) == []
    assert [o["id"] for o in get(0, limit=1)] == [first]
    warm, warm_headers = create_run_row(client, prompt_version_id=default, warm_start=True)
    everything = client.get(f"/api/runs/{warm}/overrides", headers=warm_headers).json()
    assert len(everything) == 3
    assert client.get(f"/api/runs/{run_id}/overrides?after=-1", headers=headers).status_code == 422


def test_label_and_pair_columns_are_stored_as_sent(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    sent = datetime(2026, 12, 1, 10, 8, 0, 123458, tzinfo=UTC)
    records = [label(f"c{i}", v, created_at=sent.isoformat(), latency_s=0.125 * i)
               for i, v in enumerate((1.0, 0.0, 0.25, None))]  # fmt: skip
    assert post(client, run_id, headers, "l:0-4", labels=records).json()["applied"]
    stored = rows(
        client,
        select(Caption.text, Label.value, Label.parse_status, Label.latency_ms, Label.created_at)
        .join(Caption)
        .order_by(Caption.text),
    )
    # SQLite keeps no time zone: the UTC wall time comes back naive.
    assert [(t, v, s, ms, at.replace(tzinfo=None)) for t, v, s, ms, at in stored] == [
        ("c0", 1.0, "ok", 0.0, sent.replace(tzinfo=None)),
        ("c1", 0.0, "ok", 125.0, sent.replace(tzinfo=None)),
        ("c2", 0.25, "ok", 250.0, sent.replace(tzinfo=None)),
        ("c3", None, "parse_failure", 375.0, sent.replace(tzinfo=None)),
    ]
    if client.app.state.engine.dialect.name == "sqlite":
        # The text SQLAlchemy writes everywhere else: SQLite compares timestamps as text.
        raw = rows(client, select(text("created_at")).select_from(Label).limit(1))
        assert raw[0][0] == "2026-12-01 10:08:00.123458"
    pair_run, pair_headers = create_run_row(
        client, prompt_version_id=label_version(client, "default", "pair")
    )
    pairs = [pair("c0", "c1", 2, created_at=sent.isoformat()), pair("c2", "c3", 0)]
    assert post(client, pair_run, pair_headers, "p:0-2", pair_labels=pairs).json()["rows"] == 2
    a, b = Caption.__table__.alias("a"), Caption.__table__.alias("b")
    stored_pairs = rows(
        client,
        select(a.c.text, b.c.text, PairLabel.preference, PairLabel.run_id)
        .join(a, a.c.id == PairLabel.caption_a_id)
        .join(b, b.c.id == PairLabel.caption_b_id)
        .order_by(a.c.text),
    )
    assert [tuple(r) for r in stored_pairs] == [
        ("c0", "c1", 2, pair_run),
        ("c2", "c3", 0, pair_run),
    ]


def test_a_labels_mode_and_failure_reach_sql_and_the_caption_browser(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    failed = label(WALL, None, failure="no <label>FOO</label> or BAR in the answer", mode="score")
    response = post(client, run_id, headers, "labels:0-2", labels=[label(GOLD, 1.0), failed])
    assert response.status_code == 200, response.text
    items = client.get("/api/captions", params={"run_id": run_id}).json()["items"]
    by_text = {c["text"]: c["labels"][0] for c in items}
    assert (by_text[GOLD]["mode"], by_text[GOLD]["failure"]) == ("generate", None)
    assert by_text[WALL]["parse_status"] == "parse_failure"
    assert (by_text[WALL]["mode"], by_text[WALL]["failure"]) == (
        "score", "no <label>FOO</label> or BAR in the answer",
    )  # fmt: skip
