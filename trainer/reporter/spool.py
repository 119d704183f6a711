"""The run dir's jsonl files are the reporter's spool.

Every record is appended to its file before anything else sees it, so the reporter only ships
byte ranges of the files and remembers, in ``reporter.json``, how far the backend has
acknowledged each one. A range gets its batch id from its offsets (``labels.jsonl:0-5120``), and
is written down as pending *before* it is sent: after a crash between "acknowledged" and
"offset saved", the same range goes out again under the same id, and the backend, which has seen
that id, writes nothing. Only whole lines are read; a cut last line waits for its newline.
"""

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from oni_core.run_layout import REPORTER_STATE_FILE

MAX_ROWS = 5_000  # rows per batch (the API takes up to 10k labels, 50k metric points)
MAX_BYTES = 4 * 1024 * 1024  # of file per batch: keeps a body well under the API's bound


@dataclass(frozen=True)
class Range:
    file: str
    start: int
    end: int

    @property
    def batch_id(self) -> str:
        return f"{self.file}:{self.start}-{self.end}"


class SpoolState:
    """Acknowledged offsets per file, and the range in flight; saved atomically (rename)."""

    def __init__(self, run_dir: Path, state_file: str = REPORTER_STATE_FILE) -> None:
        self.path = run_dir / state_file
        self.offsets: dict[str, int] = {}
        self.pending: dict[str, tuple[int, int]] = {}
        if self.path.exists():
            state = json.loads(self.path.read_text())
            self.offsets = {k: int(v) for k, v in state.get("offsets", {}).items()}
            self.pending = {k: (int(a), int(b)) for k, (a, b) in state.get("pending", {}).items()}

    def begin(self, span: Range) -> None:
        self.pending[span.file] = (span.start, span.end)
        self._save()

    def commit(self, span: Range) -> None:
        self.offsets[span.file] = span.end
        self.pending.pop(span.file, None)
        self._save()

    def _save(self) -> None:
        state = {"offsets": self.offsets, "pending": self.pending}
        tmp = self.path.with_suffix(".json.tmp")
        with tmp.open("w") as f:
            json.dump(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)


def read_lines(
    path: Path, start: int, add: Callable[[bytes, int], int], end: int | None = None
) -> int:
    """Feed whole lines from ``start`` to ``add(line, offset)`` (which answers how many rows the
    line made); up to ``end`` when given (a pending range), else until MAX_ROWS or MAX_BYTES.
    Returns the offset after the last line fed."""
    pos = start
    rows = 0
    if not path.exists():
        return pos
    with path.open("rb") as f:
        f.seek(start)
        while (pos < end) if end is not None else (rows < MAX_ROWS and pos - start < MAX_BYTES):
            line = f.readline()
            if not line.endswith(b"\n"):  # end of file, or a line still being written
                break
            rows += add(line, pos)
            pos += len(line)
    return pos
