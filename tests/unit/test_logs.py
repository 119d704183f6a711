"""ONI_LOG_LEVEL and ONI_LOG_FORMAT govern ONI's own loggers (oni.*) as `oni serve` configures
them: readable lines by default, one JSON object a line on request, the level honoured."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import ValidationError

from backend.settings import Settings

ROOT = Path(__file__).resolve().parents[2]
# What `oni serve` does before uvicorn starts, then a line from the supervisor's logger.
SCRIPT = """
import logging, logging.config
from backend.logs import log_config
from backend.settings import Settings
s = Settings()
logging.config.dictConfig(log_config(s.log_level, s.log_format))
logging.getLogger("oni.supervisor").info("run %s: started", 7)
logging.getLogger("oni.supervisor").warning("run %s: cannot read its state", 8)
"""


def _stderr(**env: str) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=60,
        env={**os.environ, **env},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stderr.splitlines()


def test_info_lines_print_by_default_as_readable_lines() -> None:
    lines = _stderr()
    assert len(lines) == 2
    assert lines[0].endswith("INFO    oni.supervisor: run 7: started")


def test_json_lines_and_the_level() -> None:
    (line,) = _stderr(ONI_LOG_FORMAT="json", ONI_LOG_LEVEL="WARNING")
    entry = json.loads(line)
    assert (entry["level"], entry["logger"], entry["message"]) == (
        "warning", "oni.supervisor", "run 8: cannot read its state",
    )  # fmt: skip


def test_a_bad_setting_names_itself() -> None:
    with pytest.raises(ValidationError, match="log_format"):
        Settings(log_format="xml")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="log_level"):
        Settings(log_level="loud")  # type: ignore[arg-type]
