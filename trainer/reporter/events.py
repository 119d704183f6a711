"""Run events (trainer started / finished, annotator circuit breaker opened / closed), appended
to ``events.jsonl`` in the run dir, which the reporter ships like the other records."""

import json
import time
from pathlib import Path
from typing import Any

from oni_core.run_layout import EVENTS_FILE


def append_event(run_dir: Path, kind: str, message: str = "", **payload: Any) -> None:
    line = json.dumps(
        {"kind": kind, "message": message, "payload": {**payload, "wall_time": time.time()}}
    )
    # One write of one whole line: the trainer and its annotator process both append here.
    with (run_dir / EVENTS_FILE).open("a") as f:
        f.write(line + "\n")
