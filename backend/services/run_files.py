"""A run's files as the dashboard lists and serves them: everything under its run directory
(config, train log, checkpoints, TensorBoard summaries, the trainer's JSON lines) but the secret
its trainer reports with, and nothing outside it."""

from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from backend.services.errors import FieldError
from oni_core.run_layout import LLM_KEY_FILE, TOKEN_FILE

MAX_FILES = 2_000  # a run directory holds tens of files; a listing stops here
# Credentials: never listed, never served.
HIDDEN = frozenset({TOKEN_FILE, LLM_KEY_FILE})


@dataclass(frozen=True)
class RunFile:
    path: str  # relative to the run directory, with /
    size: int
    modified: datetime
    kind: str


def _kind(path: Path) -> str:
    name = path.name
    if name.endswith(".pth"):
        return "checkpoint"
    if name.startswith("events.out.tfevents"):
        return "tensorboard"
    if name.endswith(".jsonl"):
        return "records"
    if name.endswith((".log", "_log.txt")):
        return "log"
    if name.endswith(".json"):
        return "config"
    return "other"


def list_files(run_dir: Path) -> tuple[list[RunFile], bool]:
    """The run's files, sorted by path, and whether the listing stopped at MAX_FILES."""
    if not run_dir.is_dir():
        return [], False
    files: list[RunFile] = []
    for path in sorted(run_dir.rglob("*")):
        if not path.is_file() or path.is_symlink() or path.name in HIDDEN:
            continue
        if len(files) == MAX_FILES:
            return files, True
        stat = path.stat()
        files.append(
            RunFile(
                path=path.relative_to(run_dir).as_posix(),
                size=stat.st_size,
                modified=datetime.fromtimestamp(stat.st_mtime, UTC),
                kind=_kind(path),
            )  # fmt: skip
        )
    return files, False


def run_file(run_dir: Path, relative: str) -> Path:
    """The file ``relative`` names inside ``run_dir``; FieldError (404 or 422, naming ``path``)
    for anything else: missing, hidden, a directory, or outside the run directory."""
    root = run_dir.resolve()
    path = (root / relative).resolve()
    if not path.is_relative_to(root) or path == root:
        raise FieldError("path", f"{relative!r} is not inside the run directory", 422)
    if path.name in HIDDEN or not path.is_file():
        raise FieldError("path", f"run directory has no file {relative!r}", 404)
    return path


def tensorboard_command(run_dir: Path) -> str:
    """The line that opens the run's summaries (Sample Factory writes them under train/run)."""
    return f"tensorboard --logdir {run_dir}"
