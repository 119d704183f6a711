"""The installs the docs give resolve as written: pip resolves them from the package index.

vllm==0.34.0 once sat in a `gpu` extra that could never resolve (its torch and fastapi pins
conflict with the project's, and the index lacks its flashinfer-python), and nothing noticed. A
dry run resolves without downloading the wheels or installing anything: ~20-45 s on 2 cores.
tests/unit/test_deployment_files.py checks that the docs and the vLLM image follow the same pin.
"""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REQUIREMENTS = ROOT / "requirements" / "vllm.txt"


def resolve(tmp_path: Path, *args: str) -> dict[str, str]:
    """What a fresh venv would install (name as pip normalises it: version), by the project
    venv's pip (Python 3.11, as every venv the docs make), ignoring what it has installed."""
    report = tmp_path / "r.json"
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--dry-run", "--ignore-installed", "--quiet",
         "--report", str(report), *args],
        capture_output=True, text=True, timeout=300, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-4000:]
    return {
        item["metadata"]["name"].lower().replace("_", "-"): item["metadata"]["version"]
        for item in json.loads(report.read_text())["install"]
    }


@pytest.mark.timeout(360)  # past the run's 300 s: a slow index fails naming the command
def test_make_vllm_resolves_to_its_pin(tmp_path: Path) -> None:
    pinned = [line for line in REQUIREMENTS.read_text().splitlines() if line.startswith("vllm==")]
    assert len(pinned) == 1, pinned
    installs = resolve(tmp_path, "-r", str(REQUIREMENTS))
    assert installs.get("vllm") == pinned[0].partition("==")[2], installs.get("vllm")


@pytest.mark.timeout(360)
def test_pip_install_of_the_project_with_its_models_resolves(tmp_path: Path) -> None:
    """`pip install -e '.[llm,models]'` (docs/gpu.md): the trainer with the embedded LLM server
    and ELLM-BoW's embeddings, without the Makefile."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    installs = resolve(tmp_path, "-e", ".[llm,models]")
    for pin in [*project["dependencies"], *extras["llm"], *extras["models"]]:
        name, exact, version = pin.partition("==")
        if exact:  # torch's local version (+cpu, +cu128) is the machine's
            resolved = installs.get(name.split("[")[0].lower(), "").split("+")[0]
            assert resolved == version, (pin, resolved)
