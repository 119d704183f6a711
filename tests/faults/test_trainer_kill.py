"""kill -9 of a trainer mid-run (a reliability rule): the backend marks the run failed; resumed, it
goes on from its last checkpoint with its own labels reloaded from SQL, and no label the backend had
acknowledged before the kill is missing afterwards, or asked of the LLM again."""

import json
import os
import signal
import time
from pathlib import Path

import httpx

from tests.support.backend_process import BackendProcess, kill_group
from tests.support.ports import free_port
from tests.support.run_harness import (
    launch,
    metric_max,
    records,
    run_dir,
    sqlite_engine,
    stored_labels,
    trainer_pid,
    wait_for,
)
from trainer.llm_server import ServerProcess
from trainer.reporter.reporter import metric_points


def _checkpoints(train_dir: Path) -> list[Path]:
    return sorted(train_dir.glob("**/checkpoint_p0/*.pth"))


def test_a_killed_trainer_fails_and_resumes_from_its_checkpoint_and_its_labels(
    tmp_path: Path, llm_server: ServerProcess
) -> None:
    backend = BackendProcess(tmp_path, free_port(), "--no-demo", ONI_LLM_URL=llm_server.url)
    with backend:
        headers = backend.token("automation")
        run_id = launch(backend, headers, steps=30_000, save_every_sec=5)
        job = run_dir(tmp_path, run_id)
        train = job / "train"
        engine = sqlite_engine(tmp_path)

        def ready(run: dict) -> bool:
            if run["env_steps"] <= 0 or not _checkpoints(train):
                return False
            with engine.connect() as db:
                return len(stored_labels(db, run_id)) >= 5

        wait_for(backend, run_id, ready, "labels in SQL and a checkpoint")
        os.kill(trainer_pid(job), signal.SIGKILL)
        failed = wait_for(
            backend, run_id, lambda r: r["status"] == "failed", "failed", 60, allow_failed=True
        )
        assert failed["exit_code"] == 128 + signal.SIGKILL, failed
        kill_group(job)  # the killed trainer's workers, so that they cannot write any more
        time.sleep(1)

        # What the backend had acknowledged when the trainer died.
        acknowledged = json.loads((train / "reporter.json").read_text())["offsets"]
        with (train / "labels.jsonl").open("rb") as f:
            acked_bytes = f.read()[: acknowledged.get("labels.jsonl", 0)]
        acked = {json.loads(line)["caption"] for line in acked_bytes.splitlines()
                 if json.loads(line)["status"] == "ok"}  # fmt: skip
        with engine.connect() as db:
            before = stored_labels(db, run_id)
        assert acked and acked <= set(before)
        offsets = {f: (train / f).stat().st_size for f in ("labels.jsonl", "metrics.jsonl")}
        log_offset = (job / "train.log").stat().st_size
        checkpoint_steps = failed["env_steps"]

        resumed = httpx.post(f"{backend.url}/api/runs/{run_id}/resume", headers=headers)
        assert resumed.status_code == 200, resumed.text
        wait_for(backend, run_id, lambda r: r["status"] == "succeeded", "the resumed run")

        log = (job / "train.log").read_text(errors="replace")[log_offset:]
        assert "Loading state from checkpoint" in log, log[-3000:]
        # It went on from the checkpoint: its first new points are not back at step 0.
        new_points = [p for r in records(train / "metrics.jsonl", offsets["metrics.jsonl"])
                      for p in metric_points(r)]  # fmt: skip
        assert new_points and min(p["env_step"] for p in new_points) > 0
        with engine.connect() as db:
            after = stored_labels(db, run_id)
            reloaded = metric_max(db, run_id, "oni_annotator_sql_reloaded")
        # Nothing acknowledged is missing; nothing in SQL before the kill was asked again.
        assert set(before) <= set(after) and all(after[c] == v for c, v in before.items())
        new_answers = records(train / "labels.jsonl", offsets["labels.jsonl"])
        assert not {r["caption"] for r in new_answers if r["llm_calls"] > 0} & set(before)
        ok_before = {c for c, v in before.items() if v is not None}
        assert reloaded is not None and reloaded >= len(ok_before)
        print(
            f"\nkill -9 at {checkpoint_steps} env steps; {len(acked)} labels acknowledged, "
            f"{len(before)} in SQL before, {len(after)} after; {reloaded:.0f} reloaded from SQL"
        )
        engine.dispose()
