"""The run page in a real browser against a real `oni serve`, through a proxy that cuts the
connection mid-run (frontend/e2e/live_reconnect.mjs): after the reconnect the curves equal the
database point for point and the status is current; then the run page's, Compare's and
Captions' downloads, clicked."""

from pathlib import Path

import httpx
import pytest

from backend.settings import REPO_ROOT
from tests.support.backend_process import BackendProcess
from tests.support.dashboard_flow import require_browser, run_flow
from tests.support.ports import free_port


@pytest.fixture(autouse=True)
def _browser_ready() -> None:
    require_browser()


def test_a_cut_stream_resumes_without_losing_a_point(tmp_path: Path) -> None:
    # The supervisor is off: the run is a row the flow reports into through ingest.
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_SUPERVISE="false")
    with backend:
        admin = backend.token("admin")
        body = {"task": "score", "method": "retrieval", "seeds": [0], "label_source": "none"}
        launched = httpx.post(f"{backend.url}/api/runs", json=body, headers=admin, timeout=30)
        assert launched.status_code == 201, launched.text
        run_id = launched.json()["runs"][0]["id"]
        token = admin["Authorization"].removeprefix("Bearer ")
        output = run_flow("live_reconnect", backend, tmp_path, str(run_id), token=token)
        assert "reconnected with Last-Event-ID m" in output
        assert "Captions: downloaded oni-captions.csv" in output
        run = httpx.get(f"{backend.url}/api/runs/{run_id}", timeout=10).json()
        assert run["status"] == "cancelled"
    assert (REPO_ROOT / "docs" / "screenshots" / "run-downloads.png").stat().st_size > 10_000
