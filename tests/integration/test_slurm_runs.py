"""A run launched through the API on the real Slurm test cluster: the supervisor submits it,
stores the batch script with the run, follows it to running, and the API's cancel reaches
`scancel`."""

import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.db.models import Run
from tests.support.api import issue_token
from tests.support.databases import make_settings
from tests.support.slurm_cluster import SlurmCluster

pytestmark = pytest.mark.slurm
TIMEOUT_S = 60


def test_launch_watch_cancel_on_slurm(
    slurm_cluster: SlurmCluster, sqlite_url: str, tmp_path: Path
) -> None:
    settings = make_settings(
        sqlite_url, tmp_path, slurm_enabled=True, slurm_trainer_cpus=1, cancel_grace_s=2
    )
    with TestClient(create_app(settings)) as client:
        headers = issue_token(client, "automation")
        body = {"scheduler": "slurm", "label_source": "scripted", "steps": 10_000_000}
        launched = client.post("/api/runs", json=body, headers=headers)
        assert launched.status_code == 201, launched.text
        run_id = launched.json()["runs"][0]["id"]

        supervisor = client.app.state.supervisor
        deadline = time.monotonic() + TIMEOUT_S
        run = client.get(f"/api/runs/{run_id}").json()
        while run["status"] != "running":
            assert run["status"] in ("queued", "starting"), run
            assert time.monotonic() < deadline, run
            supervisor.tick()
            time.sleep(0.5)
            run = client.get(f"/api/runs/{run_id}").json()

        assert run["scheduler_id"] and run["script"].startswith("#!")
        assert f"--job-name=oni-run-{run_id}" in run["script"]
        assert "--run-id" in run["script"] and "oni_" not in run["script"]  # no token inside
        job_id = run["scheduler_id"]
        assert _squeue(slurm_cluster).get(job_id) == "RUNNING"

        cancelled = client.post(f"/api/runs/{run_id}/cancel", headers=headers)
        assert cancelled.json()["status"] == "cancelled"
        while job_id in _squeue(slurm_cluster):
            assert time.monotonic() < deadline + TIMEOUT_S, "scancel did not end the job"
            time.sleep(0.5)
        supervisor.tick()
        with client.app.state.session_factory() as session:
            assert session.get(Run, run_id).status == "cancelled"


def _squeue(cluster: SlurmCluster) -> dict[str, str]:
    """Live jobs: id -> state."""
    lines = cluster.run("squeue", "-h", "-o", "%A %T").stdout.split("\n")
    return dict(line.split() for line in lines if line.strip())
