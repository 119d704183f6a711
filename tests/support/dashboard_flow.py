"""The dashboard's browser flows (frontend/e2e/<name>.mjs: Debian's Chromium driven by
playwright-core) run against a real `oni serve` from the e2e and security tests."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from backend.settings import REPO_ROOT
from tests.support.backend_process import BackendProcess

FRONTEND = REPO_ROOT / "frontend"
E2E = FRONTEND / "e2e"
CHROMIUM = Path("/usr/bin/chromium")
FLOW_TIMEOUT_S = 300
LOG_TAIL_CHARS = 3000


def require_browser() -> None:
    """Fail, not skip, when what the flows need is missing: `make test` builds the dashboard and
    installs Chromium (make system-deps)."""
    missing = [
        what
        for what, ok in (
            ("frontend/dist (npm run build)", (FRONTEND / "dist" / "index.html").is_file()),
            ("node", shutil.which("node") is not None),
            ("playwright-core (npm ci)", (FRONTEND / "node_modules" / "playwright-core").is_dir()),
            (f"{CHROMIUM} (make system-deps)", CHROMIUM.is_file()),
        )
        if not ok
    ]
    if missing:
        pytest.fail(f"browser tests need: {', '.join(missing)}")


def _text(captured: bytes | str | None) -> str:
    # TimeoutExpired holds bytes even under text=True.
    if isinstance(captured, bytes):
        return captured.decode(errors="replace")
    return captured or ""


def run_flow(
    name: str,
    backend: BackendProcess,
    artifact_dir: Path,
    *args: str,
    token: str = "",
    timeout_s: float = FLOW_TIMEOUT_S,
) -> str:
    """Run `node frontend/e2e/<name>.mjs <backend.url> *args` (env ONI_ADMIN_TOKEN=token,
    ONI_ARTIFACT_DIR=artifact_dir) under a timeout; assert it exited 0 and, when a token is given,
    that the token is nowhere in its output. Returns the output (the steps it logged)."""
    env = {**os.environ, "ONI_ADMIN_TOKEN": token, "ONI_ARTIFACT_DIR": str(artifact_dir)}
    try:
        done = subprocess.run(
            ["node", str(E2E / f"{name}.mjs"), backend.url, *args],
            env=env, capture_output=True, text=True, timeout=timeout_s, cwd=REPO_ROOT,
        )  # fmt: skip
    except subprocess.TimeoutExpired as err:
        pytest.fail(
            f"{name} ran past {timeout_s} s:\n{_text(err.stdout)}\n{_text(err.stderr)}"
            f"\n--- serve.log ---\n{backend.log()[-LOG_TAIL_CHARS:]}"
        )
    output = f"{done.stdout}\n{done.stderr}"
    assert done.returncode == 0, (
        f"{name} failed:\n{output}\n--- serve.log ---\n{backend.log()[-LOG_TAIL_CHARS:]}"
    )
    if token:
        assert token not in output, f"{name} printed the admin token"
    return output
