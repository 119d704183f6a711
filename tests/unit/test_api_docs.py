"""docs/api.md works: its Python example runs against the real app (SQLite and PostgreSQL), and
every curl line's method and path is one the OpenAPI schema has.

The runs the example launches are driven the way a trainer drives them (a run token, ingest
batches) and ended through the run lifecycle; nothing of the API is replaced.
"""

import re
import shlex
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.db.models import Run
from backend.db.session import make_session_factory
from backend.services.runs import transition
from backend.services.tokens import create_token
from tests.support.api import issue_token
from tests.support.databases import make_settings

DOC = Path(__file__).resolve().parents[2] / "docs" / "api.md"
EXAMPLE_FIRST_LINE = "# oni_api.py"
HELPFUL, WALL = "You find 12 gold pieces.", "It's a wall."


def doc_blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", DOC.read_text(), flags=re.DOTALL)


def load_example() -> ModuleType:
    (source,) = [b for b in doc_blocks("python") if b.startswith(EXAMPLE_FIRST_LINE)]
    module = ModuleType("oni_api")  # not __main__: the example's main() does not run
    exec(compile(source, str(DOC), "exec"), module.__dict__)
    return module


@pytest.fixture
def app_client(database_url: str, tmp_path: Path) -> Iterator[TestClient]:
    # An LLM URL, as a real backend has (the default launch labels with the LLM); nothing
    # calls it, since no trainer runs here.
    settings = make_settings(database_url, tmp_path, llm_url="http://127.0.0.1:9/v1")
    with TestClient(create_app(settings)) as client:
        yield client


def label(caption: str, value: float) -> dict[str, Any]:
    return {
        "kind": "label", "caption": caption, "value": value, "goal": "default",
        "prompt_sha256": "0" * 64, "model": "test-model", "mode": "generate", "status": "ok",
        "raw": "<label>FOO</label>" if value else "<label>BAR</label>", "latency_s": 0.5,
        "llm_calls": 1, "created_at": datetime.now(UTC).isoformat(),
    }  # fmt: skip


def train_and_finish(client: TestClient, run_id: int, seed: int) -> None:
    """What a trainer and the supervisor do to a run: start it, report 10 points and two
    labels through the ingest API with the run's own token, then end it."""
    factory = make_session_factory(client.app.state.engine)
    with factory() as session:
        run = session.get(Run, run_id)
        transition(session, run, "starting")
        _token, secret = create_token(session, f"run-{run_id}", "run", run_id=run_id)
        session.commit()
    batch = {
        "batch_id": "m:0-1",
        "metrics": [
            {"key": "reward", "env_step": 1000 * i, "wall_time": 1e9 + i, "value": i + seed}
            for i in range(10)
        ],
        "labels": [label(HELPFUL, 1.0), label(WALL, 0.0)],
        "caption_counts": {HELPFUL: 3, WALL: 40},
    }
    headers = {"Authorization": f"Bearer {secret}"}
    response = client.post(f"/api/runs/{run_id}/ingest", json=batch, headers=headers)
    assert response.status_code == 200, response.text
    with factory() as session:
        transition(session, session.get(Run, run_id), "succeeded")
        session.commit()


def test_the_python_example_runs_against_the_api(app_client: TestClient) -> None:
    oni_api = load_example()
    admin = app_client
    admin.headers.update(issue_token(app_client, "admin"))  # as `oni token create --role admin`
    secret = oni_api.create_token(admin, "ci")
    # Not entered: the app is already started, and a second lifespan would start it again.
    api = TestClient(app_client.app, headers={"Authorization": f"Bearer {secret}"})
    launched = oni_api.launch_sweep(
        api, task="score", method="classification", steps=1_000_000, llm_model="test-model"
    )
    runs, group_id = launched["runs"], launched["group"]["id"]
    assert [r["seed"] for r in runs] == [0, 1, 2]
    assert {r["status"] for r in runs} == {"queued"}
    for run in runs:
        train_and_finish(app_client, run["id"], run["seed"])

    group = oni_api.wait_for_group(api, group_id, poll_s=0.01, timeout_s=10)
    assert group["statuses"] == {"succeeded": 3}
    first = runs[0]
    events = list(oni_api.follow(api, first["id"]))
    # A fresh stream says where it starts (the points stored per key), then the run's status.
    assert [event for event, _data in events] == ["position", "status"]
    assert events[0][1] == {"counts": {"reward": 10}}
    assert events[1][1]["status"] == "succeeded"

    reward = oni_api.curves(api, first["id"], "reward")["reward"]
    assert reward["stored"] == 10 and reward["env_step"][-1] == 9000
    (band,) = oni_api.compare(api, "reward", [group_id])
    assert band["n"] == 3 and band["mean"][-1] == pytest.approx(10.0)  # 9 + mean seed 1

    helpful = list(oni_api.captions(api, run_id=first["id"], label="helpful"))
    assert [c["text"] for c in helpful] == [HELPFUL]
    everything = list(oni_api.captions(api, run_id=first["id"], limit=1))  # two pages
    assert [c["text"] for c in everything] == [WALL, HELPFUL]  # most seen first

    made = oni_api.override(admin, helpful[0]["id"], first["prompt_version_id"], 0.0, "no")
    assert made["author"] == "test-admin" and made["value"] == 0.0
    unhelpful = list(oni_api.captions(api, run_id=first["id"], label="unhelpful"))
    assert {c["text"] for c in unhelpful} == {HELPFUL, WALL}
    # An automation token may not override labels: the example's split of roles holds.
    refused = api.post("/api/overrides", json={"caption_id": 1, "prompt_version_id": 1,
                                               "value": 1.0})  # fmt: skip
    assert refused.status_code == 403


def curl_requests() -> list[tuple[str, str]]:
    """(method, path) of every curl command in the doc's shell blocks."""
    requests = []
    for block in doc_blocks("sh"):
        for command in block.replace("\\\n", " ").splitlines():
            # `$(curl ...)`: the command substitution's curl is a word of its own.
            words = shlex.split(command.replace("$(", "$( "), comments=True)
            while "curl" in words:
                words = words[words.index("curl") + 1 :]
                end = words.index("|") if "|" in words else len(words)
                call, words = words[:end], words[end:]
                method = call[call.index("-X") + 1] if "-X" in call else "GET"
                (url,) = [w for w in call if "/api/" in w]
                requests.append((method, "/api/" + url.split("/api/", 1)[1].split("?")[0]))
    return requests


def test_every_curl_call_in_the_doc_is_an_endpoint(tmp_path: Path) -> None:
    paths = create_app(make_settings("sqlite://", tmp_path)).openapi()["paths"]
    templates = [(re.sub(r"\{[^}]+\}", "[^/]+", p), p) for p in paths]
    requests = curl_requests()
    job = {
        ("POST", "/api/tokens"), ("POST", "/api/runs"), ("GET", "/api/groups/$GROUP"),
        ("GET", "/api/runs/$RUN/stream"), ("GET", "/api/runs/$RUN/metrics"),
        ("GET", "/api/compare"), ("GET", "/api/captions"), ("POST", "/api/overrides"),
    }  # fmt: skip
    assert job <= set(requests), job - set(requests)
    for method, path in requests:
        matches = [p for pattern, p in templates if re.fullmatch(pattern, path)]
        assert matches, f"{method} {path} is no endpoint"
        assert any(method.lower() in paths[p] for p in matches), f"{method} {path}"
