"""The reporter against a real backend (uvicorn on a port, stopped and restarted on the same
port): outages spool to the run dir and replay, nothing lost, nothing doubled; ``oni report``;
warm start and overrides in the annotator process; one real training run that reports."""

import json
import os
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest
import uvicorn
from sqlalchemy import Engine, select

from backend.app import create_app
from backend.db.models import (
    Caption,
    CaptionStat,
    Event,
    Label,
    LabelOverride,
    Metric,
    PromptVersion,
    Run,
)
from backend.db.session import make_session_factory
from backend.services.tokens import create_token
from backend.settings import Settings
from oni_core.annotations import LabelRecord
from oni_core.run_layout import REJECTED_FILE, REPORTER_STATE_FILE
from tests.doubles.misbehaving_llm_server import MisbehavingLLMServer
from tests.support.api import create_run_row
from trainer.annotator.annotator import AnnotatorConfig
from trainer.annotator.process import AnnotatorLabelSource
from trainer.annotator.prompts import PromptSpec
from trainer.reporter.client import BackendClient, BackendLink
from trainer.reporter.reporter import Reporter, metric_points

ONI = [sys.executable, "-m", "backend.cli"]


class LiveBackend:
    """The real app served by uvicorn in a thread; ``stop`` closes the port, ``start`` reopens
    the same one. ``app`` makes it usable with conftest's ``create_run_row``."""

    def __init__(self, database_url: str, data_dir: Path) -> None:
        settings = Settings(
            database_url=database_url, data_dir=data_dir, frontend_dist=data_dir / "none",
            supervise=False,
        )  # fmt: skip
        self.app = create_app(settings)
        self.port = 0
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None
        self._socket: socket.socket | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def engine(self) -> Engine:
        return self.app.state.engine

    def start(self) -> None:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(("127.0.0.1", self.port))
        sock.listen(128)
        self.port = sock.getsockname()[1]
        config = uvicorn.Config(self.app, log_level="warning", timeout_graceful_shutdown=2)
        self._server, self._socket = uvicorn.Server(config), sock
        self._thread = threading.Thread(
            target=self._server.run, kwargs={"sockets": [sock]}, daemon=True
        )
        self._thread.start()
        deadline = time.monotonic() + 30
        while not self._server.started:
            assert self._thread.is_alive() and time.monotonic() < deadline, "backend did not start"
            time.sleep(0.02)

    def stop(self) -> None:
        assert self._server and self._thread and self._socket
        self._server.should_exit = True
        self._thread.join(timeout=15)
        self._socket.close()
        self._server = self._thread = self._socket = None


@pytest.fixture
def backend(database_url: str, tmp_path: Path) -> Iterator[LiveBackend]:
    live = LiveBackend(database_url, tmp_path / "backend")
    live.start()
    try:
        yield live
    finally:
        if live._server is not None:
            live.stop()
        live.engine.dispose()


def run_link(backend: LiveBackend, tmp_path: Path, **run: Any) -> BackendLink:
    run_id, headers = create_run_row(backend, **run)
    token_file = tmp_path / f"run-{run_id}.token"
    token_file.write_text(headers["Authorization"].removeprefix("Bearer ") + "\n")
    return BackendLink(
        backend.url, run_id, str(token_file), warm_start=run.get("warm_start", False)
    )


def run_prompt(backend: LiveBackend, run_id: int) -> PromptVersion:
    with make_session_factory(backend.engine)() as session:
        run = session.get(Run, run_id)
        return session.get(PromptVersion, run.prompt_version_id)


class RunDir:
    """Writes a run dir's files the way the trainer's writers do (whole lines, appended)."""

    def __init__(self, path: Path, run_id: int | None) -> None:
        self.path = path
        self.run_id = run_id
        path.mkdir(parents=True, exist_ok=True)
        self.step = 0

    def append(self, name: str, lines: list[str]) -> None:
        with (self.path / name).open("a") as f:
            f.write("".join(line + "\n" for line in lines))

    def metrics(self, n: int) -> None:
        records = []
        for _ in range(n):
            self.step += 100
            records.append(
                {"kind": "train", "env_step": self.step, "wall_time": time.time(),
                 "policy_loss": 0.1, "fps": 1000.0, "oni_label_coverage": 0.5, "flag": True,
                 "loss_nan": float("nan"), "note": "text is not a stat"}
            )  # fmt: skip
        self.append("metrics.jsonl", [json.dumps(r) for r in records])

    def labels(self, captions: list[str], **fields: Any) -> None:
        fields = {"prompt_sha256": "0" * 64, **fields}
        records = [
            LabelRecord(
                caption=c, value=float("gold" in c), goal="default",
                model="test-model", mode="score", status="ok", raw="{}", latency_s=0.1,
                llm_calls=1, created_at=datetime.now(UTC), run_id=self.run_id, **fields,
            ).model_dump_json()
            for c in captions
        ]  # fmt: skip
        self.append("labels.jsonl", records)

    def captions(self, counts: dict[str, int]) -> None:
        self.append("captions.jsonl", [json.dumps({"counts": counts})])

    def event(self, kind: str, **payload: Any) -> None:
        line = json.dumps({"kind": kind, "message": "", "payload": payload})
        self.append("events.jsonl", [line])


def expected(run_dir: Path) -> dict[str, Any]:
    """What SQL must hold for a run dir: every whole line of its files, once."""

    def lines(name: str) -> list[dict[str, Any]]:
        path = run_dir / name
        if not path.exists():
            return []
        text = path.read_text()
        return [json.loads(line) for line in text[: text.rfind("\n") + 1].splitlines()]

    captions: Counter[str] = Counter()
    for record in lines("captions.jsonl"):
        captions.update(record["counts"])
    points = [p for r in lines("metrics.jsonl") for p in metric_points(r)]
    return {
        "metrics": Counter((p["key"], p["env_step"], p["value"]) for p in points),
        "labels": Counter((r["caption"], r["value"]) for r in lines("labels.jsonl")),
        "captions": dict(captions),
        "events": Counter(r["kind"] for r in lines("events.jsonl")),
    }


def stored(engine: Engine, run_id: int) -> dict[str, Any]:
    with make_session_factory(engine)() as session:
        metrics = session.execute(
            select(Metric.key, Metric.env_step, Metric.value).where(Metric.run_id == run_id)
        )
        labels = session.execute(
            select(Caption.text, Label.value).join(Caption).where(Label.run_id == run_id)
        )
        captions = session.execute(
            select(Caption.text, CaptionStat.count)
            .join(Caption)
            .where(CaptionStat.run_id == run_id)
        )
        events = session.scalars(select(Event.kind).where(Event.run_id == run_id))
        return {
            "metrics": Counter(map(tuple, metrics)),
            "labels": Counter(map(tuple, labels)),
            "captions": dict(map(tuple, captions)),
            # Lifecycle events ("status") are the backend's own, not the trainer's.
            "events": Counter(k for k in events if k != "status"),
        }


def wait_for(condition: Callable[[], bool], timeout: float = 30, what: str = "") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def test_the_reporter_spools_through_an_outage_and_replays_exactly_once(
    backend: LiveBackend, tmp_path: Path
) -> None:
    link = run_link(backend, tmp_path)
    files = RunDir(tmp_path / "run", link.run_id)
    files.event("trainer_started")
    files.metrics(30)
    files.labels([f"You see {i} gold pieces." for i in range(20)] + ["It's a wall."])
    files.captions({"It's a wall.": 12, "You see 1 gold pieces.": 2})
    reporter = Reporter(files.path, link, interval_s=0.2)
    reporter.start()
    try:
        wait_for(lambda: stored(backend.engine, link.run_id) == expected(files.path), what="sync")
        backend.stop()
        files.metrics(20)
        files.labels([f"A door {i}." for i in range(7_000)])  # more than one batch
        files.captions({"It's a wall.": 3, "A door 1.": 1})
        # The newest metrics line is still being written: it must wait for its newline.
        with (files.path / "metrics.jsonl").open("a") as f:
            f.write('{"kind": "train", "env_step": 99999, "wall_time": 1.0, "fps"')
        time.sleep(1.5)  # the reporter retries (and spools) meanwhile
        assert reporter.is_alive()
        backend.start()
        with (files.path / "metrics.jsonl").open("a") as f:
            f.write(": 5.0}\n")
        files.event("trainer_finished")
        assert reporter.close(timeout_s=60)
    finally:
        reporter.close(timeout_s=1)
    final = stored(backend.engine, link.run_id)
    assert final == expected(files.path)
    assert final["metrics"][("fps", 99999, 5.0)] == 1
    assert sum(final["labels"].values()) == 7_021
    assert final["captions"]["It's a wall."] == 15
    assert not (files.path / REJECTED_FILE).exists()
    state = json.loads((files.path / REPORTER_STATE_FILE).read_text())
    assert state["pending"] == {}
    assert state["offsets"]["labels.jsonl"] == (files.path / "labels.jsonl").stat().st_size


class CrashAfterPostClient(BackendClient):
    """A test double of a reporter killed between the backend's answer and saving its offsets:
    the POST goes through, then the process 'dies' (an exception nothing in the reporter
    catches)."""

    class Killed(BaseException):
        pass

    def ingest(self, body: bytes) -> dict[str, Any]:
        self.answer = super().ingest(body)
        raise self.Killed


class RecordingClient(BackendClient):
    """The real client, keeping the backend's answers for the test to read."""

    def __init__(self, link: BackendLink) -> None:
        super().__init__(link)
        self.answers: list[dict[str, Any]] = []

    def ingest(self, body: bytes) -> dict[str, Any]:
        self.answers.append(super().ingest(body))
        return self.answers[-1]


def test_a_reporter_killed_after_the_post_resends_the_same_batch_and_nothing_doubles(
    backend: LiveBackend, tmp_path: Path
) -> None:
    link = run_link(backend, tmp_path)
    files = RunDir(tmp_path / "run", link.run_id)
    files.labels([f"gold {i}" for i in range(10)])
    crashing = CrashAfterPostClient(link)
    with pytest.raises(CrashAfterPostClient.Killed):
        Reporter(files.path, link, client=crashing).flush()
    assert crashing.answer["applied"]
    first_batch = crashing.answer["batch_id"]
    # Written while the reporter was dead: the resent batch must still be exactly the first one.
    files.labels([f"gold {i}" for i in range(10, 15)])
    recording = RecordingClient(link)
    Reporter(files.path, link, client=recording).flush()
    sent = recording.answers
    assert sent[0] == {"batch_id": first_batch, "applied": False, "rows": 10}
    assert [s["applied"] for s in sent[1:]] == [True]
    assert stored(backend.engine, link.run_id)["labels"] == expected(files.path)["labels"]
    assert sum(expected(files.path)["labels"].values()) == 15


def test_bad_batches_and_lines_are_set_aside_and_the_rest_goes_on(
    backend: LiveBackend, tmp_path: Path
) -> None:
    link = run_link(backend, tmp_path)
    files = RunDir(tmp_path / "run", link.run_id)
    files.labels(["gold a"], prompt_version_id=run_prompt(backend, link.run_id).id + 1000)
    files.append("metrics.jsonl", ['{"kind": "train", "env_st{"kind": "train"}'])
    files.metrics(3)
    reporter = Reporter(files.path, link)
    reporter.flush()
    rejected = [json.loads(line) for line in (files.path / REJECTED_FILE).read_text().splitlines()]
    assert {r.get("batch_id", "").split(":")[0] for r in rejected} == {"labels.jsonl", ""}
    assert any(r.get("file") == "metrics.jsonl" and r["offset"] == 0 for r in rejected)
    batch = next(r for r in rejected if "batch_id" in r)
    assert batch["status"] == 422 and batch["detail"][0]["loc"][-1] == "prompt_version_id"
    assert sum(stored(backend.engine, link.run_id)["metrics"].values()) == 3 * 4
    assert reporter.batches_rejected == 1


def test_oni_report_replays_a_finished_run_once(backend: LiveBackend, tmp_path: Path) -> None:
    link = run_link(backend, tmp_path)
    files = RunDir(tmp_path / "run", link.run_id)
    files.event("trainer_started")
    files.metrics(5)
    files.labels(["gold x", "plain y"])
    files.captions({"gold x": 4})
    files.event("trainer_finished")

    def report(token_file: str, timeout: float = 30) -> subprocess.CompletedProcess:
        return subprocess.run(
            [*ONI, "report", "--out", str(files.path), "--url", backend.url, "--run-id",
             str(link.run_id), "--token-file", token_file, "--timeout-s", str(timeout)],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip

    wrong = tmp_path / "wrong.token"
    wrong.write_text("oni_not-this-runs-token")
    refused = report(str(wrong))
    assert refused.returncode == 1 and "refuses" in refused.stderr
    assert "oni_not-this-runs-token" not in refused.stderr + refused.stdout
    assert sum(stored(backend.engine, link.run_id)["events"].values()) == 0
    done = report(link.token_file)
    assert done.returncode == 0, done.stderr
    assert stored(backend.engine, link.run_id) == expected(files.path)
    again = report(link.token_file)
    assert again.returncode == 0 and "0 batches sent" in again.stderr
    assert stored(backend.engine, link.run_id) == expected(files.path)
    backend.stop()
    files.metrics(1)
    down = report(link.token_file, timeout=2)
    assert down.returncode == 1 and "unreachable" in down.stderr
    assert down.stderr.count("unreachable") <= 2, "one line per outage, not one per retry"


def _admin_token_file(backend: LiveBackend, path: Path, role: str = "admin") -> Path:
    with make_session_factory(backend.engine)() as session:
        _, secret = create_token(session, f"test-{role}", role)
        session.commit()
    path.write_text(secret + "\n")
    return path


def test_oni_import_makes_a_standalone_run_a_run_of_the_backend(
    backend: LiveBackend, tmp_path: Path
) -> None:
    files = RunDir(tmp_path / "standalone", run_id=None)
    (files.path / "run").mkdir()
    config = {
        "oni_task": "score", "oni_method": "retrieval", "oni_llm_goal": "default", "seed": 3,
        "train_for_env_steps": 20000, "policy_preset": "small", "device": "cpu",
        "oni_label_source": "llm", "oni_llm_model": "test-model", "oni_llm_mode": "score",
        "oni_beta": 0.1, "oni_prompt_file": "", "oni_motif_model": "",
    }  # fmt: skip
    (files.path / "run" / "config.json").write_text(json.dumps(config))
    files.event("trainer_started")
    files.metrics(4)
    shipped = PromptSpec.shipped("default", "label")
    files.labels(["gold x", "plain y"], prompt_sha256=shipped.sha256)
    files.captions({"gold x": 4, "plain y": 1})
    files.event("trainer_finished", exit_code=0)
    admin = _admin_token_file(backend, tmp_path / "admin.token")

    def oni_import(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [*ONI, "import", *args, "--url", backend.url, "--timeout-s", "60"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip

    done = oni_import(str(files.path), "--token-file", str(admin), "--name", "from-elsewhere")
    assert done.returncode == 0, done.stdout + done.stderr
    run_id = int(done.stdout.split(" is run ")[1].split()[0])
    assert "every record stored" in done.stdout and "a new prompt version" not in done.stdout
    got = stored(backend.engine, run_id)
    assert got["events"].pop("imported") == 1  # the backend's own, beside the trainer's
    assert got == expected(files.path)
    with make_session_factory(backend.engine)() as session:
        run = session.get(Run, run_id)
        version = session.get(PromptVersion, run.prompt_version_id)
        assert (run.name, run.status, run.seed, run.task) == (
            "from-elsewhere",
            "succeeded",
            3,
            "score",
        )
        assert run.config["steps"] == 20000 and run.env_steps == 400
        # Its labels are stored against the shipped prompt's version, matched by its text.
        assert (version.goal_name, version.template) == ("default", shipped.template)
        copied = Path(run.run_dir) / "train"
    assert json.loads((copied / "run" / "config.json").read_text()) == config
    assert (copied / "metrics.jsonl").read_bytes() == (files.path / "metrics.jsonl").read_bytes()

    # Labels of a prompt text not at hand, or files with an automation token: refused, no row.
    runs_before = _count_runs(backend)
    other = RunDir(tmp_path / "other", run_id=None)
    (other.path / "run").mkdir()
    (other.path / "run" / "config.json").write_text(json.dumps(config))
    other.labels(["gold z"])
    unknown = oni_import(str(other.path), "--token-file", str(admin))
    assert unknown.returncode == 2 and "prompt sha256 000000000000" in unknown.stderr
    automation = _admin_token_file(backend, tmp_path / "automation.token", role="automation")
    files_refused = oni_import(str(files.path), "--token-file", str(automation))
    assert files_refused.returncode == 1 and "HTTP 403" in files_refused.stderr
    assert _count_runs(backend) == runs_before


def _count_runs(backend: LiveBackend) -> int:
    with make_session_factory(backend.engine)() as session:
        return len(session.scalars(select(Run.id)).all())


def add_override(engine: Engine, caption: str, version: int, value: float) -> None:
    with make_session_factory(engine)() as session:
        caption_id = session.scalar(select(Caption.id).where(Caption.text == caption))
        session.add(
            LabelOverride(caption_id=caption_id, prompt_version_id=version, value=value, author="t")
        )
        session.commit()


def test_the_annotator_warm_starts_from_sql_and_follows_overrides(
    backend: LiveBackend, tmp_path: Path
) -> None:
    earlier = run_link(backend, tmp_path)
    version = run_prompt(backend, earlier.run_id)
    old = RunDir(tmp_path / "earlier", earlier.run_id)
    old.labels(["You see gold.", "A wall."])
    Reporter(old.path, earlier).flush()

    link = run_link(backend, tmp_path, warm_start=True)
    prompt = PromptSpec(
        goal="default", kind="label", system_prompt=version.system_prompt,
        template=version.template, id=version.id,
    )  # fmt: skip
    with MisbehavingLLMServer(delay_s=0) as llm:
        cfg = AnnotatorConfig(
            url=llm.url, model=llm.model, mode="score", timeout_s=2.0, run_id=link.run_id,
            prompt=prompt, backend=link,
        )  # fmt: skip
        source = AnnotatorLabelSource(cfg, tmp_path / "run" / "labels.jsonl")
        try:
            labels: dict[str, float] = {}
            source.offer({"You see gold.": 1, "A wall.": 1, "Some gold here.": 1})

            def poll_until(condition: Callable[[], bool], what: str) -> None:
                def check() -> bool:
                    labels.update(source.poll())
                    return condition()

                wait_for(check, timeout=40, what=what)

            poll_until(lambda: len(labels) == 3, "warm start and one LLM label")
            # Score mode: the LLM's soft label, P(FOO) = 0.9 from the double.
            assert labels == {"You see gold.": 1.0, "A wall.": 0.0, "Some gold here.": 0.9}
            assert not any("A wall." in p or "You see gold." in p for p in llm.prompts)
            add_override(backend.engine, "You see gold.", version.id, 0.0)
            poll_until(lambda: labels["You see gold."] == 0.0, "the override")
            time.sleep(1.2)  # the next stats message
            source.poll()
            stats = source.stats()
            assert stats["oni_annotator_warm_start_labels"] == 2
            assert stats["oni_annotator_overrides"] == 1
            assert len(llm.prompts) == 1
        finally:
            source.close()


def test_a_training_run_reports_metrics_labels_and_caption_counts(
    sqlite_url: str, tmp_path: Path
) -> None:
    backend = LiveBackend(sqlite_url, tmp_path / "backend")
    backend.start()
    try:
        link = run_link(backend, tmp_path)
        version = run_prompt(backend, link.run_id)
        prompt_file = tmp_path / "prompt.json"
        prompt_file.write_text(json.dumps({
            "id": version.id, "goal": "default", "kind": "label",
            "system_prompt": version.system_prompt, "template": version.template,
        }))  # fmt: skip
        out = tmp_path / "run"

        def train(out: Path, link: BackendLink, *extra: str) -> subprocess.CompletedProcess:
            return subprocess.run(
                [*ONI, "train", "--out", str(out), "--steps", "3000", "--method", "retrieval",
                 "--preset", "small", "--workers", "1", "--max-episode-steps", "300",
                 "--label-source", "llm", "--llm-url", llm.url, "--llm-model", llm.model,
                 "--llm-mode", "score", "--report-url", backend.url, "--run-id",
                 str(link.run_id), "--report-token-file", link.token_file,
                 "--prompt-file", str(prompt_file), *extra],
                env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True,
                timeout=300,
            )  # fmt: skip

        with MisbehavingLLMServer(delay_s=0) as llm:
            result = train(out, link)
            # A second run with warm start begins with every label of the first.
            second = run_link(backend, tmp_path, warm_start=True)
            warm = train(tmp_path / "second", second, "--warm-start")
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
        assert "Traceback" not in result.stderr
        assert Path(link.token_file).read_text().strip() not in result.stdout + result.stderr
        final = stored(backend.engine, link.run_id)
        assert final == expected(out)
        keys = {key for key, _step, _value in final["metrics"]}
        assert {"fps", "reward", "oni_label_coverage", "steps_this_session"} <= keys
        assert sum(final["labels"].values()) > 0
        assert final["events"] == {"trainer_started": 1, "trainer_finished": 1}
        with make_session_factory(backend.engine)() as session:
            run = session.get(Run, link.run_id)
            assert run.status == "running" and run.env_steps >= 3000
            assert 0 < sum(final["captions"].values()) <= run.env_steps  # blank steps: none
            versions = set(session.scalars(select(Label.prompt_version_id).distinct()))
            assert versions == {version.id}
        assert warm.returncode == 0, warm.stdout[-3000:] + warm.stderr[-3000:]
        first_captions = {caption for caption, _value in final["labels"]}
        warm_stats = [json.loads(line) for line in (tmp_path / "second" / "metrics.jsonl").open()]
        assert max(r.get("oni_annotator_warm_start_labels", 0) for r in warm_stats) == len(
            first_captions
        )
        # What the second run's LLM answered (its sink) never includes a caption it was given.
        asked = {
            json.loads(line)["caption"] for line in (tmp_path / "second" / "labels.jsonl").open()
        }
        assert asked and not asked & first_captions
    finally:
        backend.stop()
        backend.engine.dispose()
