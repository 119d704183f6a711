"""A run's log as the backend reads it: a failed run's reason from the end of its log (the
trainer's own error lines and the last line of a traceback, newest first), and the tail the run
page shows, colour codes gone."""

from pathlib import Path

from backend.services.run_log import MAX_CHARS, TAIL_BYTES, failure_reason, last_error, tail


def _log(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "train.log"
    path.write_text(text)
    return path


def test_the_newest_error_line_wins(tmp_path: Path) -> None:
    log = _log(tmp_path, (
        "[oni] steps 100/1,000 (10.0%)\n"
        "Traceback (most recent call last):\n"
        '  File "x.py", line 1, in <module>\n'
        "KeyError: 'blstats'\n"
        "[oni] error: worker process 4242 died; stopping the run\n"
        "[oni] annotator: error: TimeoutError: the LLM was slow\n"  # recovered: not the reason
    ))  # fmt: skip
    assert last_error(log) == "[oni] error: worker process 4242 died; stopping the run"
    assert failure_reason("exit code 1", log) == (
        "[oni] error: worker process 4242 died; stopping the run (exit code 1)"
    )


def test_argument_errors_tracebacks_and_colour(tmp_path: Path) -> None:
    assert last_error(_log(tmp_path, "oni train: error: --motif-model: no such file: m.pt\n")) == (
        "oni train: error: --motif-model: no such file: m.pt"
    )
    coloured = "\x1b[31mtorch.OutOfMemoryError: CUDA out of memory\x1b[0m\n"
    assert last_error(_log(tmp_path, coloured)) == "torch.OutOfMemoryError: CUDA out of memory"
    assert last_error(_log(tmp_path, "x\nAssertionError\n")) == "AssertionError"


def test_no_log_or_no_error_keeps_the_schedulers_reason(tmp_path: Path) -> None:
    assert failure_reason("exit code 1", tmp_path / "missing.log") == "exit code 1"
    assert failure_reason("exit code 1", _log(tmp_path, "[oni] steps 1/2 (50%)\n")) == "exit code 1"
    assert failure_reason(None, _log(tmp_path, "RuntimeError: boom\n")) == "RuntimeError: boom"


def test_only_the_end_of_a_long_log_is_read_and_lines_are_bounded(tmp_path: Path) -> None:
    early = "ValueError: long ago\n" + "x" * (2 * TAIL_BYTES) + "\n"
    assert last_error(_log(tmp_path, early + "done\n")) is None
    long = "RuntimeError: " + "y" * (2 * MAX_CHARS) + "\n"
    error = last_error(_log(tmp_path, long))
    assert error is not None and len(error) == MAX_CHARS and error.endswith("…")


def test_the_tail_is_plain_text(tmp_path: Path) -> None:
    log = _log(tmp_path, "one\n\x1b[36m[2026-12-17 10:00:00,000][01234] Collecting\x1b[0m\nthree\n")
    assert tail(log, 2) == (["[2026-12-17 10:00:00,000][01234] Collecting", "three"], True)
    assert tail(log, 5) == (["one", "[2026-12-17 10:00:00,000][01234] Collecting", "three"], False)
