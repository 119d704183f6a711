"""The runs table as the home of a study (SQLite and PostgreSQL): tags, notes, rename, archive,
delete, search, summary metrics, sorts and keyset pages of runs and groups."""

from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import event, func, select

from backend.db.models import Caption, Event, Label, Metric, MetricRollup, Run, RunGroup
from backend.db.session import make_session_factory
from tests.support.api import create_run_row, issue_token
from tests.support.caption_rows import label_version
from tests.support.ingest_records import label, pair, post

LAUNCH = {"task": "score", "method": "retrieval", "label_source": "scripted", "steps": 2000}


def _loc(response: Any) -> set[str]:
    assert 400 <= response.status_code < 500, response.text
    return {str(part) for error in response.json()["detail"] for part in error["loc"]}


def _ids(client: TestClient, **params: Any) -> list[int]:
    response = client.get("/api/runs", params=params)
    assert response.status_code == 200, response.text
    return [r["id"] for r in response.json()["items"]]


def _launch(client: TestClient, headers: dict[str, str], **fields: Any) -> list[dict[str, Any]]:
    response = client.post("/api/runs", json={**LAUNCH, **fields}, headers=headers)
    assert response.status_code == 201, response.text
    return response.json()["runs"]


def test_tags_note_rename_and_archive(client: TestClient) -> None:
    headers = issue_token(client, "automation")
    run = _launch(client, headers, name="first")[0]
    path = f"/api/runs/{run['id']}"
    body = {"name": "baseline", "tags": ["paper", "lr:1e-4", "paper"], "note": "β from §A"}
    patched = client.patch(path, json=body, headers=headers)
    assert patched.status_code == 200, patched.text
    out = patched.json()
    assert (out["name"], out["tags"], out["note"]) == (
        "baseline",
        ["paper", "lr:1e-4"],
        "β from §A",
    )
    # A field left out keeps its value; the run page reads the same.
    client.patch(path, json={"note": "second thoughts"}, headers=headers)
    detail = client.get(path).json()
    assert (detail["name"], detail["tags"], detail["note"]) == (
        "baseline", ["paper", "lr:1e-4"], "second thoughts",
    )  # fmt: skip

    archived = client.patch(path, json={"archived": True}, headers=headers).json()
    assert archived["archived_at"] is not None
    assert run["id"] not in _ids(client)  # hidden by default
    assert _ids(client, archived="only") == [run["id"]]
    assert run["id"] in _ids(client, archived="include")
    back = client.patch(path, json={"archived": False}, headers=headers).json()
    assert back["archived_at"] is None and run["id"] in _ids(client)

    bad = {
        "tags": {"tags": ["has space"]},
        "name": {"name": None},
        "note": {"note": "x" * 10_001},
        "archived": {"archived": None},
        "colour": {"colour": "red"},
    }
    for field, body in bad.items():
        response = client.patch(path, json=body, headers=headers)
        assert field in _loc(response), (field, response.text)
    assert client.get(path).json()["name"] == "baseline"

    assert client.patch(path, json={"note": "x"}).status_code == 401
    _other, run_headers = create_run_row(client)
    assert client.patch(path, json={"note": "x"}, headers=run_headers).status_code == 403
    assert client.patch("/api/runs/999999", json={"note": "x"}, headers=headers).status_code == 404


def test_group_tags_note_pages_and_search(client: TestClient) -> None:
    headers = issue_token(client, "automation")
    groups = []
    for i in range(5):
        runs = _launch(client, headers, name=f"sweep-{i}", seeds=[0, 1])
        groups.append(runs[0]["group_id"])
    path = f"/api/groups/{groups[1]}"
    patched = client.patch(path, json={"tags": ["ablation"], "note": "no η"}, headers=headers)
    assert patched.status_code == 200, patched.text
    assert (patched.json()["tags"], patched.json()["note"]) == (["ablation"], "no η")
    assert client.get(path).json()["note"] == "no η"
    assert "tags" in _loc(client.patch(path, json={"tags": ["a,b"]}, headers=headers))
    assert client.patch(path, json={"note": "x"}).status_code == 401

    first = client.get("/api/groups", params={"limit": 2}).json()
    second = client.get("/api/groups", params={"limit": 2, "cursor": first["next_cursor"]}).json()
    third = client.get("/api/groups", params={"limit": 2, "cursor": second["next_cursor"]}).json()
    paged = [g["id"] for page in (first, second, third) for g in page["items"]]
    assert paged == sorted(groups, reverse=True) and third["next_cursor"] is None
    found = client.get("/api/groups", params={"q": "ablation"}).json()["items"]
    assert [g["id"] for g in found] == [groups[1]]
    found = client.get("/api/groups", params={"q": "sweep-3"}).json()["items"]
    assert [g["id"] for g in found] == [groups[3]]
    assert "cursor" in _loc(client.get("/api/groups", params={"cursor": "nope"}))

    # A sweep tagged once is found, and shown tagged, through each of its seeds.
    create_run_row(client, name="loner")  # no group: never a group's tag, always its negation
    runs = client.get("/api/runs").json()["items"]
    for r in runs:
        assert r["group_tags"] == (["ablation"] if r["group_id"] == groups[1] else []), r
    members = sorted(r["id"] for r in runs if r["group_id"] == groups[1])
    assert len(members) == 2
    assert sorted(_ids(client, q="tag:ablation")) == members == sorted(_ids(client, q="ablation"))
    assert sorted(_ids(client, tag="ablation")) == members
    seeds = {r["id"] for r in runs}
    assert set(_ids(client, q="tag!=ablation")) == seeds - set(members)
    # The run's own tag and its group's find it alike, once when it carries both.
    other = next(r["id"] for r in runs if r["group_id"] == groups[2])
    for run_id in (other, members[0]):
        body = {"tags": ["ablation"]}
        assert client.patch(f"/api/runs/{run_id}", json=body, headers=headers).status_code == 200
    found = _ids(client, q="tag:ablation")
    assert sorted(found) == sorted([*members, other]) and len(set(found)) == len(found)
    assert sorted(_ids(client, q="tag:ablation", group_id=groups[1])) == members
    assert _ids(client, q=f"tag:ablation group:{groups[2]}") == [other]


def test_search_by_field_tag_and_config(client: TestClient) -> None:
    headers = issue_token(client, "automation")
    (plain,) = _launch(client, headers, name="plain_run")
    (ranked,) = _launch(client, headers, name="my ranked run", method="ranking", beta=0.5)
    (free,) = _launch(client, headers, name="free", reward_free=True, preset="cdgpt5")
    tags = {"tags": ["paper", "β_1"]}
    assert client.patch(f"/api/runs/{ranked['id']}", json=tags, headers=headers).status_code == 200
    with make_session_factory(client.app.state.engine)() as session:
        session.get(Run, plain["id"]).status = "running"
        session.get(Run, free["id"]).llm_model = "Llama-3.1-8B"
        session.commit()

    cases = {
        "ranked": [ranked["id"]],  # a part of the name
        "RANKED": [ranked["id"]],  # any case
        "paper": [ranked["id"]],  # a bare word is a tag too
        'name:"ranked run"': [ranked["id"]],
        "name:%": [],  # LIKE's wildcards match themselves
        "name:_": [plain["id"]],
        "tag:paper": [ranked["id"]],
        "tag:β_1": [ranked["id"]],  # exact, whatever the letters
        "tag:β": [],
        "tag:pape": [],
        "tag!=paper": [free["id"], plain["id"]],
        "method:ranking": [ranked["id"]],
        "status:running": [plain["id"]],
        "status!=queued": [plain["id"]],
        f"prompt:{ranked['prompt_version_id']}": [ranked["id"]],
        "model:Llama-3.1-8B": [free["id"]],
        f"id>={ranked['id']}": [free["id"], ranked["id"]],
        "beta>0.1": [free["id"], ranked["id"]],  # β 0.5 given; reward-free's is 0.5
        "beta>0.1 method:retrieval": [free["id"]],
        "config.beta<=0.1": [plain["id"]],
        "preset=cdgpt5": [free["id"]],
        "preset!=cdgpt5": [ranked["id"], plain["id"]],
        "reward_free=true": [free["id"]],
        "steps>=2000 ranked": [ranked["id"]],
        "nosuchfield>1": [],  # a config field a run lacks matches nothing
    }
    for q, expected in cases.items():
        assert _ids(client, q=q) == expected, q
    assert _ids(client, tag=["paper"]) == [ranked["id"]]

    for q in ("colour:red", "preset>small", "seed>x", 'name:"open', "beta>", "name>a"):
        response = client.get("/api/runs", params={"q": q})
        assert response.status_code == 422 and "q" in _loc(response), (q, response.text)


def _report(client: TestClient, run_id: int, headers: dict[str, str], batch: str, points: list):
    metrics = [
        {"key": key, "env_step": step, "wall_time": float(step), "value": value}
        for key, step, value in points
    ]
    response = post(client, run_id, headers, batch, metrics=metrics)
    assert response.status_code == 200, response.text


def test_summary_metrics_sorts_and_pages(client: TestClient) -> None:
    made = [create_run_row(client, status="running") for _ in range(7)]
    rewards = [3.0, None, 9.0, 1.0, None, 9.0, 5.0]
    for (run_id, headers), reward in zip(made, rewards, strict=True):
        if reward is None:
            continue
        _report(client, run_id, headers, "a", [("reward", 10, reward + 100), ("fps", 10, 50.0)])
        # The newest step is the last value, whatever order the points came in.
        _report(client, run_id, headers, "b", [("reward", 30, reward), ("reward", 20, -5.0),
                                              ("success", 30, 0.25)])  # fmt: skip
    run_id = made[0][0]
    out = client.get(f"/api/runs/{run_id}").json()
    assert out["summary"]["reward"] == {"last": 3.0, "step": 30, "best": 103.0}
    assert out["summary"]["success"] == {"last": 0.25, "step": 30, "best": 0.25}
    assert out["fps"] == 50.0 and out["env_steps"] == 30
    assert client.get(f"/api/runs/{made[1][0]}").json()["summary"] == {}

    ids = [run_id for run_id, _ in made]
    by_reward = _ids(client, sort="reward_last")
    # Ties by id, runs without a reward last.
    assert by_reward == [ids[5], ids[2], ids[6], ids[0], ids[3], ids[4], ids[1]]
    assert _ids(client, sort="reward_last", order="asc") == by_reward[::-1]
    for sort in ("created", "name", "status", "env_steps", "progress", "reward_best",
                 "success_last", "fps", "eta"):  # fmt: skip
        for order in ("asc", "desc"):
            whole = _ids(client, sort=sort, order=order)
            paged, cursor = [], None
            while True:
                params = {"sort": sort, "order": order, "limit": 2, "cursor": cursor}
                page = client.get("/api/runs", params={k: v for k, v in params.items() if v})
                assert page.status_code == 200, page.text
                paged += [r["id"] for r in page.json()["items"]]
                cursor = page.json()["next_cursor"]
                if cursor is None:
                    break
            assert paged == whole and sorted(paged) == sorted(ids), (sort, order)

    cursor = client.get("/api/runs", params={"limit": 2}).json()["next_cursor"]
    response = client.get("/api/runs", params={"sort": "name", "cursor": cursor})
    assert "cursor" in _loc(response)
    assert "sort" in _loc(client.get("/api/runs", params={"sort": "colour"}))
    assert "limit" in _loc(client.get("/api/runs", params={"limit": 1001}))


def test_sort_by_eta_soonest_first(client: TestClient) -> None:
    """ETA = the target steps left at the newest FPS, as the table shows it; runs without one
    (not running, no FPS, no target) come after every run with one."""
    made = {
        "slow": ({"steps": 1000}, "running", 5.0),  # (1000 - 30) / 5 = 194 s
        "fast": ({"steps": 1000}, "running", 50.0),  # 19.4 s
        "overshot": ({"steps": 10}, "running", 5.0),  # past its target: 0 s
        "done": ({"steps": 1000}, "succeeded", 50.0),
        "no_fps": ({"steps": 1000}, "running", None),
        "no_target": ({}, "running", 50.0),
    }
    ids = {}
    for name, (config, status, fps) in made.items():
        run_id, headers = create_run_row(client, name=name, config=config, status="running")
        points = [("reward", 30, 1.0)] + ([("fps", 30, fps)] if fps else [])
        _report(client, run_id, headers, "a", points)
        with make_session_factory(client.app.state.engine)() as session:
            session.get(Run, run_id).status = status  # type: ignore[union-attr]
            session.commit()
        ids[run_id] = name
    order = [ids[i] for i in _ids(client, sort="eta", order="asc")]
    # Runs without an ETA come last in either order, among themselves by id (as the order goes).
    assert order == ["overshot", "fast", "slow", "done", "no_fps", "no_target"]
    order = [ids[i] for i in _ids(client, sort="eta", order="desc")]
    assert order == ["slow", "fast", "overshot", "no_target", "no_fps", "done"]
    for direction in ("asc", "desc"):  # pages of 2 cross from the ETAs into the runs without
        paged, cursor = [], None
        while True:
            params = {"sort": "eta", "order": direction, "limit": 2, "cursor": cursor}
            page = client.get("/api/runs", params={k: v for k, v in params.items() if v}).json()
            paged += [r["id"] for r in page["items"]]
            if (cursor := page["next_cursor"]) is None:
                break
        assert paged == _ids(client, sort="eta", order=direction), direction


def test_sort_by_progress_of_target_steps(client: TestClient) -> None:
    """% of target steps = env steps / config steps; a run without a target (none, or 0) has no
    value and, as every float sort's, comes last descending and first ascending."""
    made = {
        "quarter": ({"steps": 1000}, 250),
        "most": ({"steps": 1000}, 900),
        "overshot": ({"steps": 100}, 500),  # past its target: above every other
        "no_target": ({}, 400),
        "zero_target": ({"steps": 0}, 400),
        "text_target": ({"steps": "1000"}, 400),  # not a number: no target
    }
    ids = {}
    for name, (config, env_steps) in made.items():
        run_id, _ = create_run_row(client, name=name, config=config, env_steps=env_steps)
        ids[run_id] = name
    desc = [ids[i] for i in _ids(client, sort="progress")]
    assert desc == ["overshot", "most", "quarter", "text_target", "zero_target", "no_target"]
    assert [ids[i] for i in _ids(client, sort="progress", order="asc")] == desc[::-1]
    first = client.get("/api/runs", params={"sort": "progress", "limit": 4}).json()
    rest = client.get(
        "/api/runs", params={"sort": "progress", "limit": 4, "cursor": first["next_cursor"]}
    ).json()
    assert [ids[r["id"]] for r in first["items"] + rest["items"]] == desc


def test_labels_and_parse_failures_are_counted_apart(client: TestClient) -> None:
    run_id, headers = create_run_row(client, status="running")
    assert client.get(f"/api/runs/{run_id}").json()["last_label_at"] is None
    batch = [label("You find gold.", 1.0), label("A wall.", 0.0), label("Huh?", None)]
    response = post(client, run_id, headers, "labels:0-3", labels=batch)
    assert response.status_code == 200, response.text
    out = client.get(f"/api/runs/{run_id}").json()
    assert (out["labels"], out["label_failures"]) == (2, 1)
    assert out["last_label_at"] is not None  # the run page's "no label for N minutes"
    ranked, headers = create_run_row(
        client, status="running", method="ranking",
        prompt_version_id=label_version(client, "default", "pair"),
    )  # fmt: skip
    failed = pair("A wall.", "Huh?", None, status="parse_failure")
    pairs = [pair("You find gold.", "A wall.", 1), failed]
    assert post(client, ranked, headers, "pairs:0-2", pair_labels=pairs).status_code == 200
    listed = {r["id"]: r for r in client.get("/api/runs").json()["items"]}
    assert (listed[run_id]["labels"], listed[run_id]["label_failures"]) == (2, 1)
    assert (listed[ranked]["labels"], listed[ranked]["label_failures"]) == (1, 1)  # pairs count


def test_paging_past_200_runs(client: TestClient) -> None:
    with make_session_factory(client.app.state.engine)() as session:
        session.add_all(
            Run(name=f"r{i}", task="score", method="none", status="succeeded", config={})
            for i in range(250)
        )
        session.commit()
    seen: list[int] = []
    cursor = None
    while True:
        page = client.get(
            "/api/runs", params={"limit": 100, **({"cursor": cursor} if cursor else {})}
        )
        seen += [r["id"] for r in page.json()["items"]]
        cursor = page.json()["next_cursor"]
        if cursor is None:
            break
    assert len(seen) == 250 == len(set(seen)) and seen == sorted(seen, reverse=True)


def test_a_page_costs_the_same_queries_for_5_or_50_runs(sqlite_client: TestClient) -> None:
    """The summary metrics, label counts and group tags of a page come with it, not a query
    per run."""
    client = sqlite_client
    with make_session_factory(client.app.state.engine)() as session:
        groups = [RunGroup(name=f"sweep-{g}", tags=[f"g{g}"]) for g in range(25)]
        session.add_all(groups)
        session.commit()
        group_ids = [g.id for g in groups]
    for i in range(50):
        run_id, headers = create_run_row(
            client, status="running", name=f"run-{i}", group_id=group_ids[i // 2]
        )
        _report(client, run_id, headers, "a", [("reward", 10, float(i)), ("fps", 10, 99.0)])
    statements: list[str] = []

    def count(*args: Any) -> None:
        statements.append(args[2])

    engine = client.app.state.engine
    event.listen(engine, "before_cursor_execute", count)
    try:
        client.get("/api/runs", params={"limit": 5, "sort": "reward_best"})
        small = len(statements)
        statements.clear()
        page = client.get("/api/runs", params={"limit": 50, "sort": "reward_best"}).json()
        large = len(statements)
    finally:
        event.remove(engine, "before_cursor_execute", count)
    assert len(page["items"]) == 50 and page["items"][0]["summary"]["reward"]["best"] == 49.0
    assert page["items"][0]["group_tags"] == ["g24"]
    assert large == small <= 4  # the runs, the label counts of captions and of pairs, the groups


def _counts(client: TestClient, run_id: int) -> dict[str, int]:
    with make_session_factory(client.app.state.engine)() as session:
        return {
            m.__tablename__: session.scalar(
                select(func.count()).select_from(m).where(m.run_id == run_id)
            )
            for m in (Metric, MetricRollup, Event, Label)
        }


@pytest.mark.parametrize("files", ["keep", "delete"])
def test_delete_a_run(client: TestClient, files: str) -> None:
    admin = issue_token(client, "admin")
    automation = issue_token(client, "automation")
    runs = _launch(client, automation, seeds=[0, 1])
    run, sibling = runs
    with make_session_factory(client.app.state.engine)() as session:
        session.get(Run, run["id"]).status = "running"
        session.commit()
    path = f"/api/runs/{run['id']}"
    # The run reports: metrics, a label and two sightings of a caption another run saw too.
    with make_session_factory(client.app.state.engine)() as session:
        target = session.get(Run, run["id"])
        Path(target.run_dir, "train").mkdir(parents=True)
        Path(target.run_dir, "train", "metrics.jsonl").write_text("{}\n")
        directory = Path(target.run_dir)
    _rid, run_token = _run_token(client, run["id"])
    _report(client, run["id"], run_token, "m", [("reward", 10, 1.0)])
    body = {"labels": [label("You see a newt.")], "caption_counts": {"You see a newt.": 2}}
    assert post(client, run["id"], run_token, "l", **body).status_code == 200
    _sid, sibling_token = _run_token(client, sibling["id"])
    assert post(client, sibling["id"], sibling_token, "s",
                caption_counts={"You see a newt.": 3}).status_code == 200  # fmt: skip

    assert client.delete(path, headers=admin).status_code == 409  # still running: cancel first
    assert client.post(f"{path}/cancel", headers=automation).status_code == 200
    assert client.delete(path).status_code == 401
    assert client.delete(path, headers=automation).status_code == 403
    assert "files" in _loc(client.delete(path, params={"files": "shred"}, headers=admin))

    response = client.delete(path, params={"files": files}, headers=admin)
    assert response.status_code == 200, response.text
    out = response.json()
    assert out["rows"]["metrics"] == 1 and out["rows"]["events"] >= 2
    assert out["rows"]["runs"] == 1 and out["labels_kept"] == 1
    assert out["group_deleted"] is False and out["files"] == (
        "deleted" if files == "delete" else "kept"
    )
    assert out["run_dir"] == str(directory)
    assert directory.exists() == (files == "keep")
    assert client.get(path).status_code == 404
    assert _counts(client, run["id"]) == {
        "metrics": 0,
        "metric_rollups": 0,
        "events": 0,
        "labels": 0,
    }
    with make_session_factory(client.app.state.engine)() as session:
        assert session.scalar(select(Caption.seen).where(Caption.text == "You see a newt.")) == 3
        kept = session.scalar(select(Label).where(Label.run_id.is_(None)))
        assert kept is not None and kept.value == 1.0
    assert client.delete(path, headers=admin).status_code == 404

    # The group's last run takes the group with it.
    client.post(f"/api/runs/{sibling['id']}/cancel", headers=automation)
    last = client.delete(f"/api/runs/{sibling['id']}", headers=admin).json()
    assert last["group_deleted"] is True
    with make_session_factory(client.app.state.engine)() as session:
        assert session.get(RunGroup, run["group_id"]) is None


def _run_token(client: TestClient, run_id: int) -> tuple[int, dict[str, str]]:
    from backend.services.tokens import create_token

    with make_session_factory(client.app.state.engine)() as session:
        _token, secret = create_token(session, f"run-{run_id}", "run", run_id=run_id)
        session.commit()
    return run_id, {"Authorization": f"Bearer {secret}"}


def test_migration_0006_backfills_the_summaries(database_url: str) -> None:
    from sqlalchemy import text

    from backend.db import migrate
    from backend.db.session import make_engine

    migrate.upgrade(database_url, "0005")
    engine = make_engine(database_url)
    try:
        with engine.begin() as conn:
            conn.execute(text(
                "INSERT INTO runs (id, name, task, method, seed, config, status, scheduler, "
                "warm_start, env_steps, created_at, updated_at) VALUES (1, 'old', 'score', 'none', "
                "0, '{}', 'succeeded', 'local', false, 30, '2026-01-01', '2026-01-01')"
            ))  # fmt: skip
            points = [("reward", 10, 7.0), ("reward", 30, 2.0), ("reward", 20, 9.0),
                      ("fps", 30, 120.0), ("len", 30, 5.0)]  # fmt: skip
            for key, step, value in points:
                conn.execute(
                    text("INSERT INTO metrics (run_id, key, env_step, wall_time, value) "
                         "VALUES (1, :key, :step, 0, :value)"),
                    {"key": key, "step": step, "value": value},
                )  # fmt: skip
        migrate.upgrade(database_url)
        with make_session_factory(engine)() as session:
            run = session.get(Run, 1)
            assert run.summary == {
                "reward": {"last": 2.0, "step": 30, "best": 9.0},
                "fps": {"last": 120.0, "step": 30, "best": 120.0},
            }
            assert (run.tags, run.note, run.archived_at) == ([], "", None)
    finally:
        engine.dispose()
