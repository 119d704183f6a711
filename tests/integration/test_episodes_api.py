"""A run's recorded episodes over the API: listed, one episode's steps with its rewards, its
frames a page at a time; a token needed as for the run's files; bad ids and ranges refused at
their field."""

from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

from oni_core.run_layout import TRACES_DIR
from tests.support.api import create_run_row, issue_token
from trainer.envs.factory import make_env
from trainer.traces.recorder import EpisodeRecorder
from trainer.traces.store import append_tagged_rewards


def _record(traces: Path, episodes: int) -> None:
    env = EpisodeRecorder(
        make_env("score", seed=2, max_episode_steps=8), traces, "w001", every=1, keep=10,
        tag_worker=1,
    )  # fmt: skip
    rng = np.random.default_rng(0)
    for _ in range(episodes):
        env.reset()
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
            done = terminated or truncated
    env.close()


def test_list_steps_and_frames_of_recorded_episodes(client: TestClient, tmp_path: Path) -> None:
    traces = tmp_path / "train" / TRACES_DIR  # the trainer's --out is <run dir>/train
    _record(traces, episodes=2)
    append_tagged_rewards(traces, np.array([[1, 2, 3]]), np.array([0.25]), np.array([0.5]))
    run_id, run_headers = create_run_row(client, run_dir=str(tmp_path))
    headers = issue_token(client, "automation")
    base = f"/api/runs/{run_id}/episodes"
    assert client.get(base).status_code == 401
    assert client.get(base, headers=run_headers).status_code == 403

    listed = client.get(base, headers=headers)
    assert listed.status_code == 200, listed.text
    episodes = listed.json()["episodes"]
    assert sorted(e["id"] for e in episodes) == ["w001-000001", "w001-000002"]
    assert all(e["source"] == "train" and e["steps"] >= 1 for e in episodes)

    got = client.get(f"{base}/w001-000002", headers=headers)
    assert got.status_code == 200, got.text
    steps = got.json()
    assert steps["frames"] == steps["steps"] + 1 == len(steps["captions"])
    assert steps["actions"][0] is None and all(isinstance(a, str) for a in steps["actions"][1:])
    assert steps["r_int"][3] == 0.25 and steps["total"][3] == 0.5 and steps["r_int"][1] is None

    query = {"start": 2, "count": 3}
    page = client.get(f"{base}/w001-000002/frames", params=query, headers=headers)
    assert page.status_code == 200, page.text
    frames = page.json()
    assert frames["start"] == 2 and frames["total"] == steps["frames"]
    assert len(frames["frames"]) == min(3, steps["frames"] - 2)
    assert [len(r) for r in frames["frames"][0]["rows"]] == [80] * 24
    assert all(0 <= c < 16 for row in frames["frames"][0]["colors"] for c in row)

    for bad, field, status in (
        (f"{base}/w001-000009", "episode", 404),
        (f"{base}/w001.000001", "episode", 422),
        (f"{base}/w001-000001/frames?count=201", "count", 422),
        (f"{base}/w001-000001/frames?start=-1", "start", 422),
    ):
        response = client.get(bad, headers=headers)
        assert response.status_code == status, (bad, response.text)
        assert response.json()["detail"][0]["loc"][-1] == field, (bad, response.text)


def test_a_run_without_episodes_lists_none(client: TestClient, tmp_path: Path) -> None:
    run_id, _ = create_run_row(client, run_dir=str(tmp_path / "never-trained"))
    listed = client.get(f"/api/runs/{run_id}/episodes", headers=issue_token(client, "automation"))
    assert listed.status_code == 200 and listed.json()["episodes"] == []
