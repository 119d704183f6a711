"""Tokens never in clear: after a real run through `oni serve`, no secret (admin, automation, the
run's own token) is in the serve log, the run's files, its log, the API's answers or the SQLite
file. The run token exists in RUN_DIR/run-token only (mode 0600)."""

import stat
from pathlib import Path

import httpx

from tests.support.backend_process import BackendProcess
from tests.support.ports import free_port
from tests.support.run_harness import launch, run_dir, wait_for


def test_no_secret_is_written_anywhere_but_the_token_file(tmp_path: Path) -> None:
    backend = BackendProcess(tmp_path, free_port(), "--no-demo")
    with backend:
        admin = backend.token("admin")
        automation = backend.token("automation")
        run_id = launch(backend, automation, steps=2_000, label_source="scripted")
        wait_for(backend, run_id, lambda r: r["status"] == "succeeded", "the run to finish")
        answers = [
            httpx.get(f"{backend.url}{path}", headers=admin, timeout=10).text
            for path in (f"/api/runs/{run_id}", f"/api/runs/{run_id}/events",
                         f"/api/runs/{run_id}/log?lines=1000", "/api/runs")
        ]  # fmt: skip
    job = run_dir(tmp_path, run_id)
    token_file = job / "run-token"
    assert stat.S_IMODE(token_file.stat().st_mode) == 0o600
    secrets = {
        "admin": admin["Authorization"].removeprefix("Bearer "),
        "automation": automation["Authorization"].removeprefix("Bearer "),
        "run": token_file.read_text().strip(),
    }
    assert all(s.startswith("oni_") for s in secrets.values())
    places = {
        str(path.relative_to(tmp_path)): path.read_bytes()
        for path in tmp_path.rglob("*")
        if path.is_file() and path != token_file
    }
    assert "serve.log" in places and "oni.db" in places
    assert f"runs/{run_id}/train.log" in places
    places |= {f"answer {i}": text.encode() for i, text in enumerate(answers)}
    leaks = [(role, where) for role, secret in secrets.items() for where, content in places.items()
             if secret.encode() in content]  # fmt: skip
    assert not leaks
