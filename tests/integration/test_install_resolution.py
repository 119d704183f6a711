"""`make vllm` installs as written: pip resolves requirements/vllm.txt from the package index.

vllm==0.34.0 once sat in a `gpu` extra that could never resolve (its torch and fastapi pins
conflict with the project's, and the index lacks its flashinfer-python), and nothing noticed. A
dry run resolves without downloading the wheels or installing anything: ~20-45 s on 2 cores.
tests/unit/test_deployment_files.py checks that the docs and the vLLM image follow the same pin.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REQUIREMENTS = ROOT / "requirements" / "vllm.txt"


@pytest.mark.timeout(360)  # past the run's 300 s: a slow index fails naming the command
def test_requirements_vllm_resolves_to_its_pin(tmp_path: Path) -> None:
    pinned = [line for line in REQUIREMENTS.read_text().splitlines() if line.startswith("vllm==")]
    assert len(pinned) == 1, pinned
    version = pinned[0].partition("==")[2]
    report = tmp_path / "r.json"
    # The project venv's pip (Python 3.11, as `make vllm`'s venv), ignoring what it has installed:
    # the resolution is the one a fresh .venv-vllm/ gets.
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--dry-run", "--ignore-installed", "--quiet",
         "--report", str(report), "-r", str(REQUIREMENTS)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-4000:]
    installs = {
        item["metadata"]["name"].lower(): item["metadata"]["version"]
        for item in json.loads(report.read_text())["install"]
    }
    assert installs.get("vllm") == version, installs.get("vllm")
