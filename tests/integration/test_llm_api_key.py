"""An LLM server that needs an API key (llama.cpp's --api_key, as vLLM's --api-key): the backend
sends ONI_LLM_API_KEY in its checks and prompt trials, hands it to runs on its own server in a
0600 file of the run directory, and never puts it on a command line, in a job's environment, in
Sample Factory's config, in the run's file listing or in a log. Against the real server."""

import json
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.cli import build_parser
from backend.db.models import Run
from backend.services.jobs import prepare_job
from backend.services.llm_check import probe
from oni_core.run_layout import LLM_KEY_FILE
from tests.support.api import issue_token
from tests.support.databases import make_settings
from tests.support.llm import LLM_READY_TIMEOUT_S
from tests.support.ports import free_port
from trainer.annotator.options import annotator_config
from trainer.config import build_cfg
from trainer.llm_server import (
    ServerProcess,
    embedded_server_command,
    start_server,
    wait_until_ready,
)

KEY = "sk-oni-test-0123456789"


@pytest.fixture(scope="module")
def keyed_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    port = free_port()
    command = [*embedded_server_command(port=port), "--api_key", KEY]
    log = tmp_path_factory.mktemp("keyed-llm") / "llm.log"
    served = command[command.index("--model_alias") + 1]
    server = start_server(command, f"http://127.0.0.1:{port}/v1", served, log)
    try:
        wait_until_ready(server.url, LLM_READY_TIMEOUT_S, server.process, api_key=KEY)
        yield server
    finally:
        server.stop()


def test_checks_and_trials_send_the_key(
    keyed_server: ServerProcess, sqlite_url: str, tmp_path: Path
) -> None:
    assert probe(keyed_server.url, 5).state == "down"
    assert "API key" in probe(keyed_server.url, 5).detail
    assert probe(keyed_server.url, 5, KEY).state == "ok"
    settings = make_settings(
        sqlite_url, tmp_path, llm_url=keyed_server.url, llm_model=keyed_server.model,
        llm_api_key=KEY,
    )  # fmt: skip
    with TestClient(create_app(settings)) as client:
        assert client.get("/api/health").json()["llm"]["state"] == "ok"
        admin = issue_token(client, "admin")
        trial = client.post(
            "/api/prompt-versions/try", headers=admin, timeout=150,
            json={"goal": "default", "template": "Rate: {caption}", "captions": ["You die..."],
                  "mode": "score", "timeout_s": 60},
        )  # fmt: skip
        assert trial.status_code == 200, trial.text
        assert trial.json()["results"][0]["parse_status"] == "ok"
        assert KEY not in client.get("/api/health").text + trial.text


def test_runs_on_the_backends_server_get_the_key_in_a_file_only(
    keyed_server: ServerProcess, sqlite_url: str, tmp_path: Path
) -> None:
    settings = make_settings(
        sqlite_url, tmp_path, llm_url=keyed_server.url, llm_model=keyed_server.model,
        llm_api_key=KEY,
    )  # fmt: skip
    with TestClient(create_app(settings)) as client:
        headers = issue_token(client, "automation")
        launch = {"task": "score", "method": "retrieval", "label_source": "llm", "steps": 2000}
        own = client.post("/api/runs", json=launch, headers=headers)
        assert own.status_code == 201, own.text  # the launch check sent the key
        other_url = f"http://127.0.0.1:{free_port()}/v1"
        other = {**launch, "llm_url": other_url}
        with client.app.state.session_factory() as session:
            own_run = session.get(Run, own.json()["runs"][0]["id"])
            job = prepare_job(session, own_run, settings)
            session.commit()
            stranger = Run(name="x", task="score", method="retrieval", config={**own_run.config},
                           llm_url=other_url, run_dir=str(tmp_path / "runs" / "other"))  # fmt: skip
            session.add(stranger)
            session.flush()
            other_job = prepare_job(session, stranger, settings)
        assert client.post("/api/runs", json=other, headers=headers).status_code == 422  # down
        key_file = job.run_dir / LLM_KEY_FILE
        assert key_file.read_text() == KEY and stat.S_IMODE(key_file.stat().st_mode) == 0o600
        assert job.command[job.command.index("--llm-api-key-file") + 1] == str(key_file)
        assert job.env["ONI_LLM_API_KEY"] == ""  # no inherited copy beside the file
        assert KEY not in " ".join(job.command) + json.dumps(job.env)
        # A run on a server its launcher chose gets no key.
        assert not (other_job.run_dir / LLM_KEY_FILE).exists()
        assert "--llm-api-key-file" not in other_job.command

        automation = issue_token(client, "automation")
        listed = client.get(f"/api/runs/{own_run.id}/files", headers=automation)
        assert LLM_KEY_FILE not in listed.text
        refused = client.get(f"/api/runs/{own_run.id}/files/{LLM_KEY_FILE}", headers=automation)
        assert refused.status_code == 404 and KEY not in refused.text

    # What the trainer makes of that command: the key in the annotator's memory, only the
    # file's name in Sample Factory's config (config.json).
    argv = job.command[job.command.index("train") :]
    cfg = build_cfg(build_parser().parse_args(argv))
    assert KEY not in json.dumps(vars(cfg), default=str)
    config = annotator_config(cfg)
    assert config.api_key == KEY and KEY not in repr(config)


def test_a_standalone_trainer_reads_the_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ONI_LLM_API_KEY", KEY)
    cfg = build_cfg(build_parser().parse_args(["train", "--out", str(tmp_path)]))
    assert annotator_config(cfg).api_key == KEY
    empty = tmp_path / "empty-key"
    empty.write_text("\n")
    args = ["train", "--out", str(tmp_path), "--llm-api-key-file", str(empty)]
    with pytest.raises(ValueError, match="holds no key"):
        annotator_config(build_cfg(build_parser().parse_args(args)))
