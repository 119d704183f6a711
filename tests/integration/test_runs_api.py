"""Launching, listing, reading and cancelling runs through the API (SQLite and PostgreSQL)."""

from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from backend.cli import build_parser
from backend.db.models import Run
from backend.services.jobs import TRAINER, trainer_command
from tests.support.api import create_run_row, issue_token
from trainer.config import build_cfg

LAUNCH = {"task": "score", "method": "retrieval", "label_source": "scripted", "steps": 2000}


def _field(response_json: dict, field: str) -> bool:
    return any(field in map(str, error["loc"]) for error in response_json["detail"])


def test_launch_a_seed_group(client: TestClient) -> None:
    headers = issue_token(client, "automation")
    response = client.post("/api/runs", json={**LAUNCH, "seeds": [1, 2, 3]}, headers=headers)
    assert response.status_code == 201, response.text
    body = response.json()
    runs = body["runs"]
    assert [r["seed"] for r in runs] == [1, 2, 3]
    assert {r["status"] for r in runs} == {"queued"}
    assert body["group"]["run_ids"] == [r["id"] for r in runs]
    assert body["group"]["statuses"] == {"queued": 3}
    # The method's prompt kind is pinned: single-caption labels for retrieval.
    version = client.get(f"/api/prompt-versions/{runs[0]['prompt_version_id']}").json()
    assert (version["goal"], version["kind"]) == ("default", "label")

    group = client.get(f"/api/groups/{body['group']['id']}").json()
    assert group["run_ids"] == body["group"]["run_ids"]
    listed = client.get("/api/runs", params={"group_id": group["id"], "sort": "created",
                                             "order": "asc"}).json()  # fmt: skip
    assert [r["id"] for r in listed["items"]] == group["run_ids"]
    assert listed["next_cursor"] is None
    detail = client.get(f"/api/runs/{runs[0]['id']}").json()
    assert detail["config"]["steps"] == 2000 and detail["script"] is None
    events = client.get(f"/api/runs/{runs[0]['id']}/events").json()
    assert [e["kind"] for e in events] == ["created"]


def test_ranking_pins_a_pair_prompt(client: TestClient) -> None:
    headers = issue_token(client, "automation")
    body = {**LAUNCH, "method": "ranking", "goal": "gold"}
    run = client.post("/api/runs", json=body, headers=headers).json()["runs"][0]
    version = client.get(f"/api/prompt-versions/{run['prompt_version_id']}").json()
    assert (version["goal"], version["kind"]) == ("gold", "pair")


def test_bad_launches_name_the_field_and_write_nothing(client: TestClient) -> None:
    headers = issue_token(client, "automation")
    label_version = client.get("/api/prompt-versions", params={"kind": "label"}).json()[0]["id"]
    cases = {
        "seeds": {**LAUNCH, "seeds": [1, 1]},
        "steps": {**LAUNCH, "steps": 10},
        "method": {**LAUNCH, "method": "nope"},
        "unknown_field": {**LAUNCH, "unknown_field": 1},
        "llm_url": {**LAUNCH, "label_source": "llm"},  # no LLM server configured in tests
        "scheduler": {**LAUNCH, "scheduler": "slurm"},  # not configured
        "prompt_version_id": {**LAUNCH, "method": "ranking", "prompt_version_id": label_version},
        "goal": {**LAUNCH, "goal": "no-such-goal"},
        "ext_coeff": {**LAUNCH, "ext_coeff": -1},
        "label_subsample": {**LAUNCH, "label_subsample": 0},
        # The trainer's launchable options, refused with the bounds and choices it declares.
        "rm_priority": {**LAUNCH, "rm_priority": "urgent"},
        "llm_concurrency": {**LAUNCH, "llm_concurrency": 0},
        "rm_floor": {**LAUNCH, "rm_floor": -1},
        "continuous_after": {**LAUNCH, "continuous_after": 2.5},
        "reward_free": {**LAUNCH, "task": "oracle", "reward_free": True},  # reward-free is Score
    }
    # Reward-free spelled both ways must agree: its extrinsic coefficient is 0.
    contradiction = {**LAUNCH, "reward_free": True, "ext_coeff": 0.1}
    for field, body in [*cases.items(), ("ext_coeff", contradiction)]:
        response = client.post("/api/runs", json=body, headers=headers)
        assert 400 <= response.status_code < 500, (field, response.text)
        assert _field(response.json(), field), (field, response.json())
    assert client.get("/api/runs").json() == {"items": [], "next_cursor": None}
    assert client.get("/api/groups").json() == {"items": [], "next_cursor": None}


def _trainer_cfg(client: TestClient, run_id: int) -> tuple[list[str], Any]:
    """The command the supervisor would start the run with, and the config it trains with."""
    with client.app.state.session_factory() as session:
        command = trainer_command(session.get(Run, run_id), client.app.state.settings, None)
    assert command[: len(TRAINER)] == TRAINER
    args, unknown = build_parser().parse_known_args(command[len(TRAINER) - 1 :])
    args.sf_args = unknown  # as `oni train` reads them: Sample Factory's own flags
    return command, build_cfg(args)


def _flag(command: list[str], flag: str) -> str:
    return command[command.index(flag) + 1]


def test_launch_the_papers_label_subsampling(client: TestClient) -> None:
    """The §5 ablation: the run keeps a tenth of its labels, as `oni train --label-subsample`."""
    headers = issue_token(client, "automation")
    body = {**LAUNCH, "label_subsample": 0.1}
    run = client.post("/api/runs", json=body, headers=headers).json()["runs"][0]
    assert run["config"]["label_subsample"] == 0.1
    command, cfg = _trainer_cfg(client, run["id"])
    assert _flag(command, "--label-subsample") == "0.1" and cfg.oni_label_subsample == 0.1
    plain = client.post("/api/runs", json=LAUNCH, headers=headers).json()["runs"][0]
    assert _trainer_cfg(client, plain["id"])[1].oni_label_subsample == 1.0


def test_launch_the_reward_models_schedule_and_the_llms_concurrency(client: TestClient) -> None:
    """The trainer's launchable options reach its real config; a run made before an option was
    launchable (its config without the key) trains with the trainer's default."""
    headers = issue_token(client, "automation")
    knobs = {"rm_priority": "paper", "llm_concurrency": 8, "rm_floor": 0.25,
             "continuous_after": 1000, "threshold": False}  # fmt: skip
    body = {**LAUNCH, "method": "classification", **knobs}
    launched = client.post("/api/runs", json=body, headers=headers)
    assert launched.status_code == 201, launched.text
    run = launched.json()["runs"][0]
    assert {k: run["config"][k] for k in knobs} == knobs
    command, cfg = _trainer_cfg(client, run["id"])
    assert (_flag(command, "--rm-priority"), _flag(command, "--llm-concurrency")) == ("paper", "8")
    assert "--no-threshold" in command
    assert (cfg.oni_rm_priority, cfg.oni_llm_concurrency, cfg.oni_rm_floor) == ("paper", 8, 0.25)
    assert (cfg.oni_continuous_after, cfg.oni_threshold) == (1000, False)

    with client.app.state.session_factory() as session:
        old = session.get(Run, run["id"])
        old.config = {k: v for k, v in old.config.items() if k not in knobs}
        session.commit()
    command, cfg = _trainer_cfg(client, run["id"])
    assert "--rm-priority" not in command and "--no-threshold" not in command
    assert (cfg.oni_rm_priority, cfg.oni_llm_concurrency, cfg.oni_rm_floor) == ("idle", 2, None)
    assert (cfg.oni_continuous_after, cfg.oni_threshold) == (25_000, True)


def test_launch_a_reward_free_run(client: TestClient) -> None:
    """Reward-free is Score with extrinsic coefficient 0 and the sparse tasks' β (appendix A)."""
    headers = issue_token(client, "automation")
    body = {**LAUNCH, "method": "classification", "reward_free": True, "seeds": [0, 1]}
    launched = client.post("/api/runs", json=body, headers=headers).json()
    run = launched["runs"][0]
    assert run["name"] == "reward_free-classification-s0" and run["task"] == "score"
    assert launched["group"]["name"] == "reward_free-classification"
    for config in (run["config"], launched["group"]["config"]):
        assert (config["reward_free"], config["ext_coeff"], config["beta"]) == (True, 0.0, 0.4)
    command, cfg = _trainer_cfg(client, run["id"])
    assert (_flag(command, "--ext-coeff"), _flag(command, "--beta")) == ("0.0", "0.4")
    assert (cfg.oni_task, cfg.oni_ext_coeff, cfg.oni_beta) == ("score", 0.0, 0.4)

    # ext_coeff 0 on Score is the same setting; a given β is kept.
    spelled = {**LAUNCH, "ext_coeff": 0}
    run = client.post("/api/runs", json=spelled, headers=headers).json()["runs"][0]
    assert (run["config"]["reward_free"], run["config"]["beta"]) == (True, 0.5)
    given = {**LAUNCH, "reward_free": True, "beta": 0.2}
    run = client.post("/api/runs", json=given, headers=headers).json()["runs"][0]
    assert _trainer_cfg(client, run["id"])[1].oni_beta == 0.2

    # Not reward-free: Score's own coefficient and β, written out as well.
    run = client.post("/api/runs", json=LAUNCH, headers=headers).json()["runs"][0]
    assert run["name"] == "score-retrieval"
    config = run["config"]
    assert (config["reward_free"], config["ext_coeff"], config["beta"]) == (False, 0.1, 0.1)
    command, cfg = _trainer_cfg(client, run["id"])
    assert (_flag(command, "--ext-coeff"), cfg.oni_ext_coeff, cfg.oni_beta) == ("0.1", 0.1, 0.1)


def test_launch_and_cancel_need_the_right_token(client: TestClient) -> None:
    assert client.post("/api/runs", json=LAUNCH).status_code == 401
    assert (
        client.post("/api/runs", json=LAUNCH, headers={"Authorization": "Bearer x"}).status_code
        == 401
    )
    run_id, run_headers = create_run_row(client, status="queued")
    assert client.post("/api/runs", json=LAUNCH, headers=run_headers).status_code == 403
    assert client.post(f"/api/runs/{run_id}/cancel", headers=run_headers).status_code == 403
    assert client.get(f"/api/runs/{run_id}").json()["status"] == "queued"


def test_cancel_a_queued_run(client: TestClient) -> None:
    headers = issue_token(client, "automation")
    run = client.post("/api/runs", json=LAUNCH, headers=headers).json()["runs"][0]
    response = client.post(f"/api/runs/{run['id']}/cancel", headers=headers)
    assert response.status_code == 200 and response.json()["status"] == "cancelled"
    assert response.json()["finished_at"] is not None
    again = client.post(f"/api/runs/{run['id']}/cancel", headers=headers)
    assert again.status_code == 409
    kinds = [e["kind"] for e in client.get(f"/api/runs/{run['id']}/events").json()]
    assert kinds == ["created", "status"]
    assert client.post("/api/runs/999999/cancel", headers=headers).status_code == 404


def test_list_filters_and_log(client: TestClient, tmp_path: Path) -> None:
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "train.log").write_text("a\n\x1b[33m[oni] steps 10/20\x1b[0m\n")
    create_run_row(client, status="running", method="classification")
    logged, _headers = create_run_row(client, status="running", run_dir=str(tmp_path / "r"))
    create_run_row(client, status="failed", method="retrieval")
    running = client.get("/api/runs", params={"status": "running"}).json()["items"]
    assert [r["method"] for r in running] == ["retrieval", "classification"]
    both = client.get("/api/runs", params={"status": ["running", "failed"]}).json()["items"]
    assert len(both) == 3
    assert client.get("/api/runs", params={"status": "bogus"}).status_code == 422
    assert client.get("/api/runs", params={"limit": 0}).status_code == 422
    log = client.get(f"/api/runs/{running[1]['id']}/log").json()
    assert log["lines"] == [] and log["path"] is None
    log = client.get(f"/api/runs/{logged}/log", params={"lines": 1}).json()
    assert (log["lines"], log["truncated"]) == (["[oni] steps 10/20"], True)  # no colour codes


def test_resume_a_failed_or_cancelled_run(client: TestClient) -> None:
    headers = issue_token(client, "automation")
    run = client.post("/api/runs", json=LAUNCH, headers=headers).json()["runs"][0]
    assert client.post(f"/api/runs/{run['id']}/resume", headers=headers).status_code == 409
    client.post(f"/api/runs/{run['id']}/cancel", headers=headers)
    resumed = client.post(f"/api/runs/{run['id']}/resume", headers=headers)
    assert resumed.status_code == 200, resumed.text
    assert resumed.json()["status"] == "queued" and resumed.json()["finished_at"] is None
    events = client.get(f"/api/runs/{run['id']}/events").json()
    assert events[-1]["payload"]["status"] == "queued"
    assert client.post(f"/api/runs/{run['id']}/resume").status_code == 401


def test_sample_factory_flags_pass_through_a_launch(client: TestClient) -> None:
    headers = issue_token(client, "automation")
    body = {**LAUNCH, "sf_args": {"gamma": 0.995, "with_wandb": True, "wandb_project": "oni"}}
    launched = client.post("/api/runs", json=body, headers=headers)
    assert launched.status_code == 201, launched.text
    run = launched.json()["runs"][0]
    assert run["config"]["sf_args"] == body["sf_args"]
    command, cfg = _trainer_cfg(client, run["id"])
    assert command[-3:] == ["--gamma=0.995", "--with_wandb=True", "--wandb_project=oni"]
    assert (cfg.gamma, cfg.with_wandb, cfg.wandb_project) == (0.995, True, "oni")
    for flags, named in (({"gama": 0.9}, "gama"), ({"gamma": "high"}, "gamma"),
                         ({"train_dir": "/elsewhere"}, "train_dir")):  # fmt: skip
        response = client.post("/api/runs", json={**LAUNCH, "sf_args": flags}, headers=headers)
        assert response.status_code == 422 and _field(response.json(), "sf_args"), response.text
        assert named in response.text
    assert len(client.get("/api/runs").json()["items"]) == 1  # the refusals wrote nothing
