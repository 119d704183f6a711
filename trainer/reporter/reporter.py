"""The reporter: ships the run dir's records to the backend, batch by batch.

It runs as a thread in the trainer's main process (``oni train --report-url``) and as ``oni
report`` (replaying what a finished run left unacknowledged). Each file is shipped in byte
ranges (spool.py); a range is committed only once the backend acknowledged it. While the backend
is unreachable the records simply stay in their files: the reporter prints one line when the
outage starts and one when it ends, and backs off exponentially in between.

A batch the backend refuses as malformed (4xx) is written to ``reporter-rejected.jsonl``, said
loudly, and skipped: retrying could never succeed. A refused token or run (401/403/404) stops the
reporter instead, without committing anything, so ``oni report`` can replay it all later.
"""

import json
import math
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from oni_core.run_layout import (
    CAPTIONS_FILE,
    LABELS_FILE,
    METRICS_FILE,
    REJECTED_FILE,
    REPORTER_STATE_FILE,
    SPOOL_FILES,
)
from trainer.reporter.client import (
    BackendClient,
    BackendLink,
    BackendUnavailable,
    BatchRejected,
    ReportingRefused,
)
from trainer.reporter.spool import Range, SpoolState, read_lines

NOT_STATS = ("kind", "env_step", "wall_time")
MAX_KEY_CHARS = 128  # metrics.key
INTERVAL_S = 2.0
MAX_BACKOFF_S = 30.0


class Batch:
    """The ingest body of one range of one file."""

    def __init__(self, file: str, on_bad_line: Callable[[str, int, bytes, str], None]) -> None:
        self.file = file
        self.on_bad_line = on_bad_line
        self.metrics: list[dict[str, Any]] = []
        self.labels: list[dict[str, Any]] = []
        self.pair_labels: list[dict[str, Any]] = []
        self.caption_counts: dict[str, int] = {}
        self.events: list[dict[str, Any]] = []

    def add(self, line: bytes, offset: int) -> int:
        """Take one line; the rows it adds to the batch."""
        try:
            record = json.loads(line)
            return self._add(record)
        except (ValueError, TypeError, KeyError, AttributeError) as error:
            # A cut line glued to the next record by a resumed run, or a line no writer of ours
            # produces: it can never be sent, and must not hold up every line after it.
            self.on_bad_line(self.file, offset, line, f"{type(error).__name__}: {error}")
            return 0

    def _add(self, record: dict[str, Any]) -> int:
        if self.file == METRICS_FILE:
            points = metric_points(record)
            self.metrics += points
            return len(points)
        if self.file == LABELS_FILE:
            (self.pair_labels if record["kind"] == "pair" else self.labels).append(record)
            return 1
        if self.file == CAPTIONS_FILE:
            new = 0
            for caption, count in record["counts"].items():
                new += caption not in self.caption_counts
                self.caption_counts[caption] = self.caption_counts.get(caption, 0) + int(count)
            return new
        self.events.append(
            {"kind": record["kind"], "message": record.get("message", ""),
             "payload": record.get("payload", {})}
        )  # fmt: skip
        return 1

    def body(self, batch_id: str) -> bytes:
        return json.dumps(
            {
                "batch_id": batch_id,
                "metrics": self.metrics,
                "labels": self.labels,
                "pair_labels": self.pair_labels,
                "caption_counts": self.caption_counts,
                "events": self.events,
            }
        ).encode()


def metric_points(record: dict[str, Any]) -> list[dict[str, Any]]:
    """A metrics.jsonl record as points: one per numeric field, named after the field."""
    step, wall_time = int(record["env_step"]), float(record["wall_time"])
    return [
        {"key": key, "env_step": step, "wall_time": wall_time, "value": float(value)}
        for key, value in record.items()
        if key not in NOT_STATS
        and isinstance(value, int | float)
        and math.isfinite(value)
        and len(key) <= MAX_KEY_CHARS
    ]


class Reporter(threading.Thread):
    def __init__(
        self,
        run_dir: Path,
        link: BackendLink,
        interval_s: float = INTERVAL_S,
        client: BackendClient | None = None,
        state_file: str = REPORTER_STATE_FILE,
    ) -> None:
        """``state_file``: where the acknowledged offsets live in ``run_dir``; another backend
        the same files go to (``oni import``) keeps its own."""
        super().__init__(name="oni-reporter", daemon=True)
        self.run_dir = run_dir
        self.link = link
        self.interval_s = interval_s
        self.client = client or BackendClient(link)
        self.state = SpoolState(run_dir, state_file)
        self.batches_sent = 0
        self.batches_rejected = 0
        self.refused: str | None = None
        self.acknowledged = False  # everything whole in the files, as of the last flush
        self._outage_since: float | None = None
        self._stopping = threading.Event()
        self._deadline = math.inf

    # --- shipping ---------------------------------------------------------------------------

    def flush(self) -> None:
        """Ship every whole line now in the files; raises BackendUnavailable (nothing lost: the
        rest goes next time) or ReportingRefused."""
        for file in SPOOL_FILES:
            while self._ship_next(file):
                pass
        self.acknowledged = True

    def _ship_next(self, file: str) -> bool:
        """Send the next range of ``file``; False once nothing whole is left in it."""
        path = self.run_dir / file
        batch = Batch(file, self._reject_line)
        if file in self.state.pending:
            start, end = self.state.pending[file]
            span = Range(file, start, read_lines(path, start, batch.add, end=end))
        else:
            start = self.state.offsets.get(file, 0)
            span = Range(file, start, read_lines(path, start, batch.add))
            if span.end == start:
                return False
            self.state.begin(span)
        try:
            self.client.ingest(batch.body(span.batch_id))
        except BatchRejected as error:
            self.batches_rejected += 1
            self._write_rejected({"batch_id": span.batch_id, "status": error.status,
                                  "detail": error.detail})  # fmt: skip
            say(
                f"error: the backend rejected batch {span.batch_id} (HTTP {error.status}); "
                f"skipped, see {self.run_dir / REJECTED_FILE}"
            )
        self.state.commit(span)
        self.batches_sent += 1
        return True

    def _reject_line(self, file: str, offset: int, line: bytes, error: str) -> None:
        self._write_rejected(
            {"file": file, "offset": offset, "error": error,
             "line": line.decode(errors="replace")[:2000]}
        )  # fmt: skip
        say(f"error: unreadable line at {file}:{offset} ({error}); skipped")

    def _write_rejected(self, entry: dict[str, Any]) -> None:
        with (self.run_dir / REJECTED_FILE).open("a") as f:
            f.write(json.dumps({**entry, "wall_time": time.time()}) + "\n")

    # --- retrying ---------------------------------------------------------------------------

    def replay(self, timeout_s: float) -> bool:
        """Flush until everything is acknowledged or ``timeout_s`` passes; True when it is."""
        self._deadline = time.monotonic() + timeout_s
        self._stopping.set()
        self.run()
        return self.acknowledged

    def run(self) -> None:
        backoff = self.interval_s
        wait = 0.0
        while True:
            stopping = self._stopping.wait(wait)
            self.acknowledged = False
            try:
                self.flush()
            except BackendUnavailable as error:
                if self._outage_since is None:
                    self._outage_since = time.monotonic()
                    say(
                        f"backend {self.link.url} unreachable ({error}); records stay in "
                        f"{self.run_dir} and are sent when it is back"
                    )
                backoff = min(backoff * 2, MAX_BACKOFF_S)
                wait = backoff
                if stopping:
                    left = self._deadline - time.monotonic()
                    if left <= 0:
                        self._left_over()
                        return
                    wait = min(wait, left)
                continue
            except ReportingRefused as error:
                self.refused = str(error)
                say(
                    f"error: the backend refuses this run's reports ({error}); reporting stopped,"
                    f" nothing was lost: fix the token or run id, then run `oni report`"
                )
                return
            if self._outage_since is not None:
                outage = time.monotonic() - self._outage_since
                say(f"backend reachable again after {outage:.0f}s; caught up")
                self._outage_since = None
            if stopping:
                return
            backoff = wait = self.interval_s

    def _left_over(self) -> None:
        say(
            f"backend still unreachable; what it has not acknowledged stays in {self.run_dir}: "
            f"replay it with `oni report --out {self.run_dir} --url {self.link.url} "
            f"--run-id {self.link.run_id} --token-file {self.link.token_file}`"
        )

    def close(self, timeout_s: float = 30.0) -> bool:
        """A final flush (retried until ``timeout_s``); True when everything was acknowledged."""
        self._deadline = time.monotonic() + timeout_s
        self._stopping.set()
        # The HTTP timeout bounds a request already in flight when the deadline passes.
        read_s = self.client.http.timeout.read
        assert read_s is not None  # BackendClient sets every timeout
        self.join(timeout_s + read_s + 1)
        self.client.close()
        return self.acknowledged


def say(message: str) -> None:
    print(f"[oni] reporter: {message}", file=sys.stderr, flush=True)
