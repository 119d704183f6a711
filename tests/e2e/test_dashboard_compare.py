"""The Compare page and the run page's curves in a real browser (Debian's Chromium driven by
playwright-core) against a real `oni serve`: two seed groups of unequal length, one seed crashed;
bands over the whole range, band types, per-run lines, log y, grouping by a config field, several
metrics; the run page's axis and smoothing, and a resume without a checkpoint refused with its
reason. The flow is frontend/e2e/compare_groups.mjs; it saves screenshots to docs/screenshots/.
"""

import math
import random
from pathlib import Path

import httpx
import pytest

from backend.db.models import Run
from backend.settings import REPO_ROOT
from tests.support.backend_process import BackendProcess
from tests.support.dashboard_flow import require_browser, run_flow
from tests.support.ports import free_port
from tests.support.run_harness import sqlite_engine

SCREENSHOTS = REPO_ROOT / "docs" / "screenshots"


@pytest.fixture(autouse=True)
def _browser_ready() -> None:
    require_browser()


def _curve(offset: float, seed: int, points: int) -> list[dict[str, float | int | str]]:
    """A rising return curve with per-seed noise and a success rate, `points` steps of 3333."""
    rng = random.Random(seed)
    out: list[dict[str, float | int | str]] = []
    for i in range(points):
        step = (i + 1) * 3333
        value = offset + 5 * math.log1p(step / 1e5) + rng.gauss(0, 0.8)
        out.append({"key": "reward", "env_step": step, "wall_time": 10.0 + i, "value": value})
        success = min(1.0, max(0.0, step / 1e6 + rng.gauss(0, 0.05)))
        out.append({"key": "success", "env_step": step, "wall_time": 10.0 + i, "value": success})
    return out


def test_compare_seed_groups_of_unequal_length(tmp_path: Path) -> None:
    # The supervisor is off: the runs are rows whose metrics the test reports itself.
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_SUPERVISE="false")
    with backend:
        admin = backend.token("admin")
        groups, crashed, cancelled = [], None, None
        for method, offset in (("retrieval", 5.0), ("none", 0.0)):
            body = {"task": "score", "method": method, "seeds": [0, 1, 2], "label_source": "none"}
            launched = httpx.post(f"{backend.url}/api/runs", json=body, headers=admin, timeout=10)
            assert launched.status_code == 201, launched.text
            groups.append(launched.json()["group"]["id"])
            for run in launched.json()["runs"]:
                # Retrieval's seed 2 crashed at 60% of the way.
                short = method == "retrieval" and run["seed"] == 2
                points = _curve(offset, run["seed"], 180 if short else 300)
                batch = {"batch_id": f"seed-{run['id']}", "metrics": points}
                ingested = httpx.post(
                    f"{backend.url}/api/runs/{run['id']}/ingest", json=batch, headers=admin,
                    timeout=30,
                )  # fmt: skip
                assert ingested.status_code == 200, ingested.text
                crashed = run["id"] if short else crashed
            cancelled = launched.json()["runs"][0]["id"]
        engine = sqlite_engine(tmp_path)
        with engine.begin() as db:
            db.execute(Run.__table__.update().where(Run.id == crashed).values(status="failed"))
        engine.dispose()
        stopped = httpx.post(
            f"{backend.url}/api/runs/{cancelled}/cancel", headers=admin, timeout=10
        )
        assert stopped.status_code == 200, stopped.text
        token = admin["Authorization"].removeprefix("Bearer ")
        output = run_flow(
            "compare_groups", backend, tmp_path, *map(str, [*groups, cancelled]), token=token
        )
        assert "SERIES_ROWS=4" in output, output  # by method (2) x metrics (2)
        assert "smooth=0.6" in output and "band=iqm" in output and "by=method" in output
        assert "RESUME_REFUSED" in output
        run = httpx.get(f"{backend.url}/api/runs/{cancelled}", timeout=10).json()
        assert run["status"] == "cancelled"  # the refused resume changed nothing
    for page in ("compare", "compare-tables", "run-detail-curves"):
        assert (SCREENSHOTS / f"{page}.png").stat().st_size > 10_000, page
