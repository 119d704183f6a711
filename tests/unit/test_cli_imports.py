"""`oni --help`, `oni --version`, `oni token ...` and the backend's start load none of torch,
Sample Factory and NLE: the command line is built from ONI's light option tables, names are
validated against light tables (oni_core/tasks.py, trainer/methods.py), and the heavy
libraries load only in the code that runs them (`oni token create` took ~15 s when they did)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("torch", "sample_factory", "nle", "gymnasium")
PROBES = {
    "the command line": "from backend.cli import build_parser\n"
    'build_parser().parse_args(["token", "list"])',
    "the backend's app": "from backend.app import create_app",
}  # fmt: skip


@pytest.mark.parametrize("what", sorted(PROBES))
def test_loads_neither_torch_nor_sample_factory_nor_nle(what: str) -> None:
    probe = f"import sys\n{PROBES[what]}\nprint(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "", f"{what} loaded: {done.stdout.strip()}"
