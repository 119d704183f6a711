"""oni_client against a real `oni serve` (SQLite and PostgreSQL): launching, listing, waiting,
and every table as a DataFrame equal to what the database holds."""

import re
import uuid
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pandas as pd
import pytest
from sqlalchemy import create_engine, text

from oni_client import ApiError, Client
from tests.support.backend_process import BackendProcess
from tests.support.ports import free_port

API_DOC = Path(__file__).resolve().parents[2] / "docs" / "api.md"
GOLD, WALL = "You find 5 gold pieces.", "It's a wall."


DATABASES = ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]


@pytest.fixture(scope="module", params=DATABASES)
def backend(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[BackendProcess]:
    data_dir = tmp_path_factory.mktemp("client-backend")
    env = {"ONI_SUPERVISE": "false"}  # the runs are rows the test reports into itself
    schema = None
    if request.param == "postgres":
        server = request.getfixturevalue("postgres_server")
        schema = f"oni_client_{uuid.uuid4().hex[:12]}"
        with create_engine(server).begin() as conn:
            conn.execute(text(f'CREATE SCHEMA "{schema}"'))
        env["ONI_DATABASE_URL"] = f"{server}?options=-csearch_path%3D{schema}"
    try:
        with BackendProcess(data_dir, free_port(), "--no-demo", **env) as process:
            yield process
    finally:
        if schema is not None:
            with create_engine(request.getfixturevalue("postgres_server")).begin() as conn:
                conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))


@pytest.fixture(scope="module")
def admin(backend: BackendProcess) -> dict[str, str]:
    return backend.token("admin")


@pytest.fixture(scope="module")
def oni(backend: BackendProcess, admin: dict[str, str]) -> Iterator[Client]:
    # An automation token, as a script has, made by the admin over the API (an `oni token
    # create` would cost another process start).
    body = {"name": "notebook", "role": "automation"}
    made = httpx.post(f"{backend.url}/api/tokens", json=body, headers=admin, timeout=30)
    assert made.status_code == 201, made.text
    with Client(backend.url, token=made.json()["token"]) as client:
        yield client


def ingest(backend: BackendProcess, admin: dict[str, str], run_id: int, **body: Any) -> None:
    body = {"batch_id": uuid.uuid4().hex, **body}
    response = httpx.post(f"{backend.url}/api/runs/{run_id}/ingest", json=body, headers=admin)
    assert response.status_code == 200, response.text


def label(caption: str, value: float | None) -> dict[str, Any]:
    return {
        "kind": "label", "caption": caption, "value": value, "goal": "default",
        "prompt_sha256": "0" * 64, "model": "test-model", "mode": "generate",
        "status": "ok" if value is not None else "parse_failure", "raw": f"answer {value}",
        "latency_s": 0.5, "llm_calls": 1, "created_at": datetime.now(UTC).isoformat(),
    }  # fmt: skip


def episode(step: int, wall: float, reward: float, success: int) -> list[dict[str, Any]]:
    fields = {"reward": reward, "len": 100.0, "success": float(success)}
    return [{"key": k, "env_step": step, "wall_time": wall, "value": v} for k, v in fields.items()]


@pytest.fixture(scope="module")
def sweep(oni: Client, backend: BackendProcess, admin: dict[str, str]) -> dict[str, Any]:
    """A 3-seed group whose runs reported episodes (two at one env step), train points and
    labels, then were cancelled."""
    launched = oni.launch(task="score", method="retrieval", seeds=[0, 1, 2], label_source="none")
    for run in launched["runs"]:
        seed = run["seed"]
        points = [p for i in range(30) for p in episode(100 * i, 1e9 + i, i + seed, i % 2)]
        points += episode(2900, 1e9 + 29.5, -1.0, 0)  # a second episode at the last step
        points += [{"key": "fps", "env_step": 50, "wall_time": 1e9, "value": 900.0}]
        ingest(backend, admin, run["id"], metrics=points, caption_counts={GOLD: 2, WALL: 5},
               labels=[label(GOLD, 1.0), label(WALL, None)] if seed == 0 else [])  # fmt: skip
    return launched


def test_launch_list_and_wait(oni: Client, sweep: dict[str, Any]) -> None:
    group_id = sweep["group"]["id"]
    ids = [r["id"] for r in sweep["runs"]]
    runs = oni.runs(group_id=group_id)
    assert sorted(runs.index) == sorted(ids) and set(runs["status"]) == {"queued"}
    assert sorted(runs["seed"]) == [0, 1, 2] and set(runs["method"]) == {"retrieval"}
    assert group_id in oni.groups().index
    with pytest.raises(TimeoutError, match="still going"):
        oni.wait(group=group_id, poll_s=0.1, timeout_s=0.3)
    for run_id in ids:
        assert oni.cancel(run_id)["status"] == "cancelled"
    done = oni.wait(group=group_id, poll_s=0.1, timeout_s=30)
    assert sorted(done.index) == sorted(ids) and set(done["status"]) == {"cancelled"}


def test_refusals_name_the_field(oni: Client, backend: BackendProcess) -> None:
    with pytest.raises(ApiError) as refused:
        oni.launch(task="score", method="retrieval", beta=-1)
    assert refused.value.status == 422
    assert any(issue["loc"][-1] == "beta" for issue in refused.value.detail)
    with pytest.raises(ApiError) as missing:
        oni.metrics(runs=[999_999])
    assert missing.value.status == 404
    with pytest.raises(ApiError) as no_token:
        Client(backend.url, token="").launch(task="score")
    assert no_token.value.status == 401


def test_metrics_and_episodes_are_the_stored_points(oni: Client, sweep: dict[str, Any]) -> None:
    first = sweep["runs"][0]["id"]
    reward = oni.metrics(runs=[first], keys=["reward"])
    assert list(reward.columns) == ["run_id", "key", "env_step", "wall_time", "value"]
    assert len(reward) == 31 and set(reward["key"]) == {"reward"}
    assert reward["env_step"].is_monotonic_increasing
    # Ties at one env step in the order written.
    assert reward["value"].tolist() == [float(i) for i in range(30)] + [-1.0]
    everything = oni.metrics(group=sweep["group"]["id"])
    assert len(everything) == 3 * (31 * 3 + 1)
    episodes = oni.episodes(group=sweep["group"]["id"])
    assert len(episodes) == 3 * 31
    one = episodes[episodes["run_id"] == first].reset_index(drop=True)
    assert one.loc[0, ["env_step", "reward", "success", "len"]].tolist() == [0, 0.0, 0.0, 100.0]
    assert one["score"].isna().all()  # a field these records did not have
    assert (one["env_step"] == 2900).sum() == 2  # two episodes at one env step stay two rows


def test_labels_captions_and_search(oni: Client, sweep: dict[str, Any], admin: dict[str, str],
                                    backend: BackendProcess) -> None:  # fmt: skip
    first = sweep["runs"][0]
    labels = oni.labels(runs=[first["id"]]).set_index("caption")
    assert labels.loc[GOLD, "value"] == 1.0 and labels.loc[GOLD, "raw_response"] == "answer 1.0"
    assert np.isnan(labels.loc[WALL, "value"])
    assert labels.loc[WALL, "parse_status"] == "parse_failure"
    override = {"caption_id": int(labels.loc[GOLD, "caption_id"]), "value": 0.0,
                "prompt_version_id": first["prompt_version_id"], "note": "checked"}  # fmt: skip
    response = httpx.post(f"{backend.url}/api/overrides", json=override, headers=admin)
    assert response.status_code == 201, response.text
    labels = oni.labels(runs=[first["id"]]).set_index("caption")
    assert labels.loc[GOLD, "override_value"] == 0.0
    assert labels.loc[GOLD, "override_note"] == "checked"

    captions = oni.captions(group=sweep["group"]["id"])
    assert len(captions) == 6 and set(captions["count"]) == {2, 5}
    assert set(captions["seen"]) == {6, 15}  # over the three runs
    found = oni.caption_search(q="gold", run_id=first["id"])
    assert found["caption"].tolist() == [GOLD] and found["override_value"].tolist() == [0.0]


def test_compare_frame(oni: Client, sweep: dict[str, Any]) -> None:
    bands = oni.compare("reward", group=sweep["group"]["id"], grid=50)
    assert {"label", "x", "mean", "lo", "hi"} <= set(bands.columns)
    assert len(bands) == 50 and (bands["lo"] <= bands["mean"]).all()


def test_the_docs_figure_runs(oni: Client, sweep: dict[str, Any], tmp_path: Path,
                              monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    """docs/api.md's paper figure, as written, from this backend's sweep."""
    (source,) = re.findall(r"```python\n(# figure\.py.*?)```", API_DOC.read_text(), re.DOTALL)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ONI_URL", str(oni.http.base_url).rstrip("/"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict[str, Any] = {}
    exec(compile(source, str(API_DOC), "exec"), namespace)
    assert (tmp_path / "figure.png").stat().st_size > 10_000
    curve = namespace["curve"]
    assert isinstance(curve, pd.DataFrame) and set(curve.index.get_level_values("method")) == {
        "retrieval"
    }
