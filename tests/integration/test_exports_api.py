"""Full-resolution exports (GET /api/exports/...) on SQLite and PostgreSQL: every row exactly
once across chunk boundaries, CSV and JSON lines, selections, errors, and no session held
between chunks."""

import csv
import io
import json
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import insert

from backend.db.models import Metric, Run, RunGroup
from backend.db.session import make_session_factory
from backend.services import exports
from tests.support.api import create_run_row
from tests.support.caption_rows import label_version, override_caption
from tests.support.ingest_records import label, pair, post
from trainer.envs.stats import STAT_FIELDS

GOLD, WALL, DOOR = "You find 5 gold pieces.", "It's a wall.", "The door opens."


@pytest.fixture(autouse=True)
def small_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    # Chunks of 7 rows: every table below spans several, with ties across their boundaries.
    monkeypatch.setattr(exports, "CHUNK_ROWS", 7)
    monkeypatch.setattr(exports, "MAX_PAGE", 5)  # the caption search's pages


def download(client: TestClient, path: str, **params: Any) -> list[dict[str, Any]]:
    """The CSV and the JSON-lines export of ``path``: the same records (CSV as text)."""
    as_csv = client.get(path, params={**params, "format": "csv"})
    assert as_csv.status_code == 200, as_csv.text
    assert as_csv.headers["content-type"].startswith("text/csv")
    assert as_csv.headers["content-disposition"].startswith("attachment; filename=")
    as_jsonl = client.get(path, params={**params, "format": "jsonl"})
    assert as_jsonl.headers["content-type"] == "application/x-ndjson"
    records = [json.loads(line) for line in as_jsonl.text.splitlines()]
    table = list(csv.DictReader(io.StringIO(as_csv.text)))
    assert len(table) == len(records)
    for row, record in zip(table, records, strict=True):
        assert {k: v for k, v in row.items() if v != ""} == {
            k: str(v) for k, v in record.items() if v not in (None, "")
        }
    return records


def insert_points(client: TestClient, run_id: int, points: list[tuple[str, int, float, float]]):
    rows = [
        {"run_id": run_id, "key": k, "env_step": s, "wall_time": w, "value": v}
        for k, s, w, v in points
    ]
    with make_session_factory(client.app.state.engine)() as session:
        session.execute(insert(Metric), rows)
        session.commit()


def test_metrics_every_point_once_in_index_order_across_chunks(client: TestClient) -> None:
    first, _ = create_run_row(client)
    second, _ = create_run_row(client)
    # Five points at each of steps 0, 10, 20 (several episodes end in one runner step), written
    # out of step order, and a second key and run.
    points = [("reward", s, 1000.0 + i, float(i)) for i, s in enumerate([20, 0, 10] * 5)]
    insert_points(client, first, points + [("fps", 5, 1.5, 900.0)])
    insert_points(client, second, [("reward", 3, 2.0, -1.0)])

    records = download(client, "/api/exports/metrics", run=[first, second])
    first_rows = [
        {"run_id": first, "key": k, "env_step": s, "wall_time": w, "value": v}
        for k, s, w, v in [*points, ("fps", 5, 1.5, 900.0)]
    ]
    second_row = {"run_id": second, "key": "reward", "env_step": 3, "wall_time": 2.0, "value": -1.0}
    by_index = sorted(first_rows, key=lambda r: (r["key"], r["env_step"], r["wall_time"]))
    expected = [*by_index, second_row]
    assert records == expected  # ties in id order: the order they were written
    reward_only = download(client, "/api/exports/metrics", run=[first], key=["reward"])
    assert [r["key"] for r in reward_only] == ["reward"] * 15


def test_group_selection_and_refusals(client: TestClient) -> None:
    with make_session_factory(client.app.state.engine)() as session:
        group = RunGroup(name="sweep", config={})
        session.add(group)
        session.commit()
        group_id = group.id
    a, _ = create_run_row(client, group_id=group_id, seed=0)
    b, _ = create_run_row(client, group_id=group_id, seed=1)
    insert_points(client, a, [("reward", 1, 1.0, 1.0)])
    insert_points(client, b, [("reward", 1, 1.0, 2.0)])
    # A run given twice (alone and in its group) is exported once.
    records = download(client, "/api/exports/metrics", group=[group_id], run=[a])
    assert [(r["run_id"], r["value"]) for r in records] == [(a, 1.0), (b, 2.0)]
    response = client.get("/api/exports/metrics", params={"group": group_id})
    assert 'filename="oni-metrics-2-runs.csv"' in response.headers["content-disposition"]

    missing = client.get("/api/exports/metrics")
    assert missing.status_code == 422 and missing.json()["detail"][0]["loc"] == ["query", "run"]
    unknown = client.get("/api/exports/labels", params={"run": 99_999})
    assert unknown.status_code == 404 and "run 99999" in unknown.json()["detail"]
    wrong = client.get("/api/exports/labels", params={"run": a, "key": "reward"})
    assert wrong.status_code == 422 and wrong.json()["detail"][0]["loc"] == ["query", "key"]
    bad_kind = client.get("/api/exports/everything", params={"run": a})
    assert bad_kind.status_code == 422 and bad_kind.json()["detail"][0]["loc"] == ["path", "kind"]
    bad_format = client.get("/api/exports/metrics", params={"run": a, "format": "xlsx"})
    assert bad_format.status_code == 422
    assert bad_format.json()["detail"][0]["loc"] == ["query", "format"]


def test_episodes_are_the_records_the_trainer_wrote(client: TestClient) -> None:
    run_id, headers = create_run_row(client)
    episodes = [
        {"env_step": 100, "wall_time": 10.0, "reward": 1.0, "len": 50, "success": 0, "gold": 5},
        {"env_step": 100, "wall_time": 10.5, "reward": 2.0, "len": 60, "success": 1, "gold": 0},
        {"env_step": 300, "wall_time": 30.0, "reward": -1.0, "len": 70, "success": 0, "scout": 9},
    ]
    train = {"env_step": 200, "wall_time": 20.0, "loss": 0.3, "fps": 1000.0}

    def points(record: dict[str, Any]) -> list[dict[str, Any]]:
        step, wall = record["env_step"], record["wall_time"]
        return [
            {"key": k, "env_step": step, "wall_time": wall, "value": float(v)}
            for k, v in record.items() if k not in ("env_step", "wall_time")
        ]  # fmt: skip

    batch = points(episodes[0]) + points(episodes[1]) + points(train) + points(episodes[2])
    assert post(client, run_id, headers, "m:0-1", metrics=batch).status_code == 200

    records = download(client, "/api/exports/episodes", run=[run_id])
    assert records == [
        {"run_id": run_id, **{k: float(v) if k not in ("env_step",) else v
                              for k, v in e.items()}}
        for e in episodes
    ]  # fmt: skip
    header = client.get("/api/exports/episodes", params={"run": run_id}).text.splitlines()[0]
    assert header.split(",") == list(exports.EPISODE_COLUMNS)


def test_episode_keys_cover_the_trainers_episode_stats() -> None:
    assert set(STAT_FIELDS) <= set(exports.EPISODE_KEYS)
    assert {"reward", "len"} <= set(exports.EPISODE_KEYS)  # Sample Factory's own


def test_labels_with_raw_answers_and_the_override_in_force(client: TestClient) -> None:
    default, gold = label_version(client, "default"), label_version(client, "gold")
    run_id, headers = create_run_row(client, prompt_version_id=default)
    other, other_headers = create_run_row(client, prompt_version_id=default)
    many = [f"caption {i:02d}" for i in range(12)]  # two chunks
    labels = [label(GOLD, 1.0), label(WALL, None), *(label(c, 0.0) for c in many)]
    assert post(client, run_id, headers, "l:0-1", labels=labels).status_code == 200
    assert post(client, other, other_headers, "l:0-1", labels=[label(DOOR, 1.0)]).status_code == 200
    override_caption(client, GOLD, default, 0.5)
    override_caption(client, GOLD, default, 0.0, note="not progress")  # the newest counts
    override_caption(client, WALL, gold, 1.0)  # another prompt version's: not this label's

    records = download(client, "/api/exports/labels", run=[run_id])
    assert sorted(r["caption"] for r in records) == sorted([GOLD, WALL, *many])
    assert [r["label_id"] for r in records] == sorted(r["label_id"] for r in records)
    by_caption = {r["caption"]: r for r in records}
    gold_row, wall_row = by_caption[GOLD], by_caption[WALL]
    assert gold_row["value"] == 1.0 and gold_row["parse_status"] == "ok"
    assert gold_row["raw_response"] == "<label> FOO </label>"
    assert gold_row["override_value"] == 0.0 and gold_row["override_note"] == "not progress"
    assert gold_row["override_author"] == "test" and gold_row["run_id"] == run_id
    assert gold_row["prompt_version_id"] == default and gold_row["model"] == "test-model"
    assert gold_row["latency_ms"] == 250.0
    assert wall_row["value"] is None and wall_row["parse_status"] == "parse_failure"
    assert wall_row["override_value"] is None
    assert all(r["run_id"] == run_id for r in records)  # not the other run's label


def test_pairs_and_captions_with_counts(client: TestClient) -> None:
    pair_prompt = label_version(client, "default", "pair")
    run_id, headers = create_run_row(client, method="ranking", prompt_version_id=pair_prompt)
    other, other_headers = create_run_row(client)
    many = {f"caption {i:02d}": i + 1 for i in range(10)}
    response = post(
        client, run_id, headers, "p:0-1",
        caption_counts={GOLD: 3, WALL: 7, **many},
        pair_labels=[pair(GOLD, WALL, 1), pair(WALL, GOLD, 0)],
    )  # fmt: skip
    assert response.status_code == 200, response.text
    assert post(client, other, other_headers, "c:0-1", caption_counts={GOLD: 4}).status_code == 200

    captions = download(client, "/api/exports/captions", run=[run_id])
    counts = {r["caption"]: (r["count"], r["seen"]) for r in captions}
    assert counts == {GOLD: (3, 7), WALL: (7, 7), **{c: (n, n) for c, n in many.items()}}
    pairs = download(client, "/api/exports/pairs", run=[run_id])
    assert [(p["caption_a"], p["caption_b"], p["preference"]) for p in pairs] == [
        (GOLD, WALL, 1), (WALL, GOLD, 0),
    ]  # fmt: skip
    assert pairs[0]["raw_response"] and pairs[0]["parse_status"] == "ok"


def test_caption_search_export_is_every_page_of_the_browser(client: TestClient) -> None:
    default = label_version(client, "default")
    run_id, headers = create_run_row(client, prompt_version_id=default)
    texts = [f"door {i:02d}" for i in range(15)] + [GOLD]
    labels = [label(t, float(i % 2)) for i, t in enumerate(texts)]
    counts = {t: i + 1 for i, t in enumerate(texts)} | {"door, never labelled": 100}
    post(client, run_id, headers, "l:0-1", labels=labels, caption_counts=counts)
    override_caption(client, "door 03", default, 0.0)

    filters = {"q": "door", "run_id": run_id, "sort": "seen"}
    pages, params = [], {**filters, "limit": 4}
    while True:
        page = client.get("/api/captions", params=params).json()
        pages += page["items"]
        if page["next_cursor"] is None:
            break
        params["cursor"] = page["next_cursor"]
    records = download(client, "/api/exports/caption-search", **filters)
    assert [r["caption_id"] for r in records] == [c["id"] for c in pages]
    assert records[0]["caption"] == "door, never labelled" and records[0]["label_id"] is None
    by_text = {r["caption"]: r for r in records}
    assert by_text["door 03"]["value"] == 1.0 and by_text["door 03"]["override_value"] == 0.0
    assert by_text["door 04"]["value"] == 0.0 and by_text["door 04"]["override_value"] is None
    helpful = download(client, "/api/exports/caption-search", **filters, label="helpful")
    # door 03 was helpful to the LLM; its override says not, and the override counts.
    assert sorted(r["caption"] for r in helpful) == [f"door {i:02d}" for i in (1, 5, 7, 9, 11, 13)]
    bad = client.get("/api/exports/caption-search", params={"label": "maybe"})
    assert bad.status_code == 422 and bad.json()["detail"][0]["loc"] == ["query", "label"]


def test_no_connection_is_held_between_chunks(client: TestClient) -> None:
    run_id, _ = create_run_row(client)
    insert_points(client, run_id, [("reward", s, float(s), 1.0) for s in range(50)])
    engine = client.app.state.engine
    factory = client.app.state.session_factory
    pieces = exports.encode(exports.run_export(factory, "metrics", [run_id]), "csv")
    next(pieces)  # the header
    lines = 0
    for piece in pieces:
        lines += piece.count(b"\n")
        # Between two chunks the export holds nothing: a slow download pins no connection.
        assert engine.pool.checkedout() == 0
        with make_session_factory(engine)() as session:  # and writers are not held up
            session.get(Run, run_id).name = f"renamed at {lines}"
            session.commit()
    assert lines == 50
