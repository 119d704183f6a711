"""GET /api/defaults: the launch form's choices and the paper's defaults."""

from fastapi.testclient import TestClient

from tests.conftest import _issue_token
from trainer.llm_server import ServerProcess


def test_defaults_carry_the_papers_values(client: TestClient) -> None:
    d = client.get("/api/defaults").json()
    assert set(d["tasks"]) == {"score", "oracle", "staircase_lvl3", "staircase_lvl4"}
    assert "motif" not in d["methods"]  # RunCreate refuses it: a form must not offer it
    # Appendix A: β is per method and differs between Score and the sparse tasks.
    assert d["paper_beta"]["retrieval"] == {
        "score": 0.1, "oracle": 0.5, "staircase_lvl3": 0.5, "staircase_lvl4": 0.5,
    }  # fmt: skip
    assert d["paper_beta"]["classification"]["oracle"] == 0.4
    assert d["paper_beta"]["ranking"]["score"] == 0.05
    # The reward-free agent (Score, ext_coeff 0) has the sparse tasks' β.
    assert d["paper_beta_reward_free"] == {
        "none": 0.0, "retrieval": 0.5, "classification": 0.4, "ranking": 0.05, "ellm_bow": 0.1,
    }  # fmt: skip
    assert d["ext_coeff"] == {
        "score": 0.1, "oracle": 10.0, "staircase_lvl3": 10.0, "staircase_lvl4": 10.0,
    }  # fmt: skip
    assert (d["eta"], d["nu_quantile"]) == (0.5, 0.5)
    assert d["schedulers"] == ["local", "slurm"] and d["llm_modes"] == ["generate", "score"]


def test_every_default_the_form_fills_in_is_a_launch_the_api_accepts(
    client: TestClient, llm_server: ServerProcess
) -> None:
    d = client.get("/api/defaults").json()
    headers = _issue_token(client, "automation")
    for method in d["methods"]:
        for task in d["tasks"]:
            body = {
                "task": task, "method": method, "goal": d["goal"], "preset": d["preset"],
                "steps": d["steps"], "seeds": d["seeds"], "beta": d["paper_beta"][method][task],
                "eta": d["eta"], "nu_quantile": d["nu_quantile"], "scheduler": "local",
                "llm_mode": d["llm_modes"][0], "llm_url": llm_server.url,
                "llm_model": llm_server.model,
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
