"""GET /api/defaults: the launch form's choices and the paper's defaults."""

from pathlib import Path

from fastapi.testclient import TestClient

from backend.db.models import Run
from backend.services.jobs import trainer_command
from tests.support.api import issue_token
from trainer.llm_server import ServerProcess
from trainer.methods import LAUNCH_OPTIONS


def test_defaults_carry_the_papers_values(client: TestClient) -> None:
    d = client.get("/api/defaults").json()
    assert set(d["tasks"]) == {"score", "oracle", "staircase_lvl3", "staircase_lvl4"}
    assert "motif" in d["methods"]  # launched with its offline reward model (motif_model)
    # Appendix A: β is per method and differs between Score and the sparse tasks.
    assert d["paper_beta"]["retrieval"] == {
        "score": 0.1, "oracle": 0.5, "staircase_lvl3": 0.5, "staircase_lvl4": 0.5,
    }  # fmt: skip
    assert d["paper_beta"]["classification"]["oracle"] == 0.4
    assert d["paper_beta"]["ranking"]["score"] == 0.05
    # The reward-free agent (Score, ext_coeff 0) has the sparse tasks' β.
    assert d["paper_beta_reward_free"] == {
        "none": 0.0, "retrieval": 0.5, "classification": 0.4, "ranking": 0.05, "ellm_bow": 0.1,
        "motif": 0.05,
    }  # fmt: skip
    assert d["ext_coeff"] == {
        "score": 0.1, "oracle": 10.0, "staircase_lvl3": 10.0, "staircase_lvl4": 10.0,
    }  # fmt: skip
    options = {o["name"]: o["default"] for o in d["options"]}
    assert (options["eta"], options["nu_quantile"]) == (0.5, 0.5)
    assert d["schedulers"] == ["local", "slurm"] and d["llm_modes"] == ["generate", "score"]


def test_defaults_list_each_launchable_option_as_the_trainer_declares_it(
    client: TestClient,
) -> None:
    d = client.get("/api/defaults").json()
    listed = {o["name"]: o for o in d["options"]}
    assert list(listed) == [o.name for o in LAUNCH_OPTIONS]
    assert {"rm_priority", "llm_concurrency", "label_subsample", "eta"} <= set(listed)
    for option in LAUNCH_OPTIONS:
        out = listed[option.name]
        assert (out["type"], out["default"], out["help"]) == (
            option.type.__name__, option.default, option.help,
        )  # fmt: skip
        assert {b: out[b] for b in ("ge", "gt", "le", "lt") if out[b] is not None} == option.bounds
        assert out["choices"] == (list(option.choices) if option.choices else None)
        assert out["methods"] == [m for m in d["methods"] if option.name in d["method_specs"][m]
                                  ["options"]]  # fmt: skip
    assert (listed["llm_concurrency"]["ge"], listed["llm_concurrency"]["le"]) == (1, 256)
    assert listed["rm_priority"]["methods"] == ["classification", "ranking"]
    assert listed["label_subsample"]["methods"] == ["retrieval", "classification"]
    assert "llm_concurrency" in d["method_specs"]["ranking"]["options"]
    # The env's options are every method's: `none` reads nothing else.
    assert d["method_specs"]["none"]["options"] == ["nethack_clock"]
    assert listed["nethack_clock"]["methods"] == d["methods"]
    ranking = d["method_specs"]["ranking"]
    assert (ranking["prompt_kind"], ranking["llm_modes"]) == ("pair", ["generate"])


def test_every_default_the_form_fills_in_is_a_launch_the_api_accepts(
    client: TestClient, llm_server: ServerProcess, tmp_path: Path
) -> None:
    d = client.get("/api/defaults").json()
    headers = issue_token(client, "automation")
    motif_model = tmp_path / "motif.pt"  # what `oni motif train` writes; only its path is read
    motif_model.write_bytes(b"")
    for method in d["methods"]:
        for task in d["tasks"]:
            body = {
                "task": task, "method": method, "goal": d["goal"], "preset": d["preset"],
                "steps": d["steps"], "seeds": d["seeds"], "beta": d["paper_beta"][method][task],
                "scheduler": "local",
                "llm_mode": d["llm_modes"][0], "llm_url": llm_server.url,
                "llm_model": llm_server.model,
                **({"motif_model": str(motif_model)} if method == "motif" else {}),
                # The method's knobs at the defaults the form shows.
                **{o["name"]: o["default"] for o in d["options"]
                   if method in o["methods"] and o["default"] is not None},
            }  # fmt: skip
            launched = client.post("/api/runs", json=body, headers=headers)
            assert launched.status_code == 201, (method, task, launched.text)
            assert launched.json()["runs"][0]["config"]["beta"] == body["beta"]
        # The form's reward-free choice: Score, reward_free, the reward-free β.
        body = {**body, "task": "score", "reward_free": True,
                "beta": d["paper_beta_reward_free"][method]}  # fmt: skip
        launched = client.post("/api/runs", json=body, headers=headers)
        assert launched.status_code == 201, (method, launched.text)
        config = launched.json()["runs"][0]["config"]
        assert (config["ext_coeff"], config["beta"]) == (0.0, body["beta"])


def test_motif_is_launched_with_its_reward_model(client: TestClient, tmp_path: Path) -> None:
    headers = issue_token(client, "automation")
    body = {"task": "score", "method": "motif", "label_source": "none"}
    for fields, field in (({}, "motif_model"), ({"motif_model": str(tmp_path / "none.pt")},
                          "motif_model")):  # fmt: skip
        refused = client.post("/api/runs", json={**body, **fields}, headers=headers)
        assert refused.status_code == 422 and field in refused.text, refused.text
    wrong = {"task": "score", "method": "retrieval", "motif_model": "m.pt"}
    assert client.post("/api/runs", json=wrong, headers=headers).status_code == 422
    model = tmp_path / "motif.pt"
    model.write_bytes(b"")
    launched = client.post("/api/runs", json={**body, "motif_model": str(model)}, headers=headers)
    assert launched.status_code == 201, launched.text
    run = launched.json()["runs"][0]
    with client.app.state.session_factory() as session:
        command = trainer_command(session.get(Run, run["id"]), client.app.state.settings, None)
    assert command[command.index("--motif-model") + 1] == str(model)
