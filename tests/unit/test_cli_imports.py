"""`oni --help`, `oni --version` and `oni token ...` start without torch or Sample Factory: the
command line is built from ONI's light option tables, and the heavy libraries load only in the
commands that run them (`oni token create` took ~15 s when they did). NLE still loads (the task
table's action sets)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PROBE = """
import sys
from backend.cli import build_parser
build_parser().parse_args(["token", "list"])
print(",".join(m for m in ("torch", "sample_factory") if m in sys.modules))
"""


def test_the_command_line_loads_neither_torch_nor_sample_factory() -> None:
    done = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "", f"loaded: {done.stdout.strip()}"
