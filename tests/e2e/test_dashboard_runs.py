"""The dashboard in a real browser (Debian's Chromium driven by playwright-core) against a real
`oni serve`: launch a run from the form and watch its curves grow live, cancel it (the Compare page
is tests/e2e/test_dashboard_compare.py). The flows are Node scripts in frontend/e2e/; they save a
screenshot of each page to docs/screenshots/.
"""

from pathlib import Path

import httpx
import pytest

from backend.settings import REPO_ROOT
from tests.support.backend_process import BackendProcess
from tests.support.dashboard_flow import require_browser, run_flow
from tests.support.ports import free_port
from trainer.llm_server import ServerProcess

SCREENSHOTS = REPO_ROOT / "docs" / "screenshots"


@pytest.fixture(autouse=True)
def _browser_ready() -> None:
    require_browser()


def _secret(headers: dict[str, str]) -> str:
    return headers["Authorization"].removeprefix("Bearer ")


def test_launch_a_run_from_the_form_and_watch_it_live(
    tmp_path: Path, llm_server: ServerProcess
) -> None:
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_LLM_URL=llm_server.url)
    with backend:
        admin = backend.token("admin")
        output = run_flow("launch_run", backend, tmp_path, token=_secret(admin))
        assert "β refused at its field" in output
        assert "FPS curve grew live" in output
        run_id = int(output.split("RUN_ID=")[1].split()[0])
        run = httpx.get(f"{backend.url}/api/runs/{run_id}", timeout=10).json()
        # The form sent what was typed, and the paper's β for retrieval on Score.
        assert run["config"]["steps"] == 20000 and run["config"]["preset"] == "small"
        assert run["config"]["beta"] == 0.1 and run["config"]["llm_mode"] == "score"
        assert run["status"] == "cancelled"
        assert run["env_steps"] > 0
    for page in ("launch", "run-detail", "runs"):
        assert (SCREENSHOTS / f"{page}.png").stat().st_size > 10_000, page


def test_the_run_table_as_the_home_of_a_study(tmp_path: Path) -> None:
    """Tags, note and rename on the run page; search kept in the URL; a chosen column and its
    sort; archive and back; paging past the first 100 runs; delete asks first and says what it
    did with the files."""
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_SUPERVISE="false")
    with backend:
        admin = backend.token("admin")
        runs = []
        for first in range(0, 108, 27):
            body = {"task": "score", "method": "none", "label_source": "none",
                    "seeds": list(range(first, first + 27))}  # fmt: skip
            launched = httpx.post(f"{backend.url}/api/runs", json=body, headers=admin, timeout=30)
            assert launched.status_code == 201, launched.text
            runs += launched.json()["runs"]
        edit, doomed = runs[3]["id"], runs[5]["id"]
        for run_id, value in ((edit, 50.0), (runs[4]["id"], 20.0)):
            batch = {"batch_id": "r", "metrics": [
                {"key": "reward", "env_step": 100, "wall_time": 1.0, "value": value}]}  # fmt: skip
            ingested = httpx.post(
                f"{backend.url}/api/runs/{run_id}/ingest", json=batch, headers=admin, timeout=10
            )
            assert ingested.status_code == 200, ingested.text
        cancelled = httpx.post(f"{backend.url}/api/runs/{doomed}/cancel", headers=admin, timeout=10)
        assert cancelled.status_code == 200, cancelled.text
        directory = tmp_path / "runs" / str(doomed)
        directory.mkdir(parents=True, exist_ok=True)

        output = run_flow(
            "runs_table", backend, tmp_path, str(edit), str(doomed), token=_secret(admin)
        )
        assert "search in URL: /runs?q=tag%3Apaper" in output
        assert f"DELETED={doomed}" in output
        assert "header fits at 390 px" in output
        run = httpx.get(f"{backend.url}/api/runs/{edit}", timeout=10).json()
        assert (run["name"], run["tags"], run["note"]) == (
            "baseline-paper",
            ["paper", "fig3"],
            "β as in appendix A",
        )
        assert run["archived_at"] is None
        assert httpx.get(f"{backend.url}/api/runs/{doomed}", timeout=10).status_code == 404
        assert directory.is_dir()
    for page in ("runs-table", "run-notes"):
        assert (SCREENSHOTS / f"{page}.png").stat().st_size > 10_000, page
