"""Reading a run's ``train.log``: its last lines for the run page, without colour codes, and why
the run failed, in the trainer's own words.

An exit code says that a run failed; the line before it says why. The trainer writes its own
errors as ``oni train: error: ...`` (bad arguments) and ``[oni] error: ...`` (a dead worker), and
anything it did not catch ends in a traceback whose last line names the exception. Sample
Factory logs the exceptions of its workers the same way.
"""

import re
from collections import deque
from pathlib import Path

# Enough for the end of a long traceback; a log is read from its end only.
TAIL_BYTES = 64 * 1024
MAX_CHARS = 500
ERROR_LINE = re.compile(
    r"^(?:oni [a-z]+: error: .+"
    r"|\[oni\] error: .+"
    r"|[A-Za-z_][\w.]*(?:Error|Exception|Exit)(?:: .*)?)$"
)
ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def strip_colour(line: str) -> str:
    """Without terminal colour codes (Sample Factory's and tqdm's), as a browser shows text."""
    return ANSI.sub("", line)


def tail(log_path: Path, lines: int) -> tuple[list[str], bool]:
    """The last ``lines`` lines without colour codes, and whether the log has more."""
    with log_path.open(errors="replace") as log:
        kept = deque(log, maxlen=lines + 1)
    return [strip_colour(line.rstrip("\n")) for line in list(kept)[-lines:]], len(kept) > lines


def last_error(log_path: Path) -> str | None:
    """The log's last error line, without colour codes; None without a log or an error."""
    try:
        with log_path.open("rb") as log:
            log.seek(0, 2)
            log.seek(max(0, log.tell() - TAIL_BYTES))
            tail = log.read().decode(errors="replace")
    except OSError:
        return None
    for line in reversed(tail.splitlines()):
        line = strip_colour(line).strip()
        if ERROR_LINE.match(line):
            return line if len(line) <= MAX_CHARS else line[: MAX_CHARS - 1] + "…"
    return None


def failure_reason(scheduler_reason: str | None, log_path: Path) -> str | None:
    """The trainer's last error with the scheduler's account after it (``... (exit code 1)``)."""
    error = last_error(log_path)
    if error is None:
        return scheduler_reason
    return f"{error} ({scheduler_reason})" if scheduler_reason else error
