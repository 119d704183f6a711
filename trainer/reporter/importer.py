"""`oni import DIR`: a standalone `oni train` run (or one copied from another cluster) becomes a
run of the backend, with its metrics, labels, caption counts, events and files.

The run's own ``config.json`` says what it trained with, its ``events.jsonl`` how it ended, and
its prompt text is the file it was pinned to (``--prompt-file``) or the shipped prompt of its
goal, checked against the ``prompt_sha256`` its labels carry. The backend creates the run
(``POST /api/runs/import``) and copies the directory when it can see it (same host); then the
reporter ships the records as a trainer's would, with offsets of its own for this backend
(``reporter-import-<run id>.json``), so an interrupted import resumes with ``oni report``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import httpx

from oni_core.run_layout import EVENTS_FILE, LABELS_FILE, RUN_CONFIG, import_state_file
from trainer.annotator.options import load_prompt_file
from trainer.annotator.prompts import PromptSpec
from trainer.methods import LAUNCH_OPTIONS, prompt_kind
from trainer.reporter.client import BackendLink, read_token
from trainer.reporter.reporter import Reporter
from trainer.reporter.spool import read_lines

# RunCreate's fields from Sample Factory's config keys (trainer/config.py, trainer/options.py):
# the launchable options' follow from their table.
FIELDS = {
    "task": "oni_task", "method": "oni_method", "goal": "oni_llm_goal", "steps":
    "train_for_env_steps", "preset": "policy_preset", "workers": "num_workers", "device": "device",
    "beta": "oni_beta", "ext_coeff": "oni_ext_coeff", "label_source": "oni_label_source",
    "llm_url": "oni_llm_url", "llm_model": "oni_llm_model", "llm_mode": "oni_llm_mode",
    "llm_max_tokens": "oni_llm_max_tokens", "max_episode_steps": "oni_max_episode_steps",
    "save_every_sec": "save_every_sec", "motif_model": "oni_motif_model",
    **{option.name: option.sf_name for option in LAUNCH_OPTIONS},
}  # fmt: skip


class NotImportable(ValueError):
    """What makes a directory unimportable, in words for the user."""


def run_spec(out: Path, name: str | None) -> dict[str, Any]:
    """The RunCreate of the run in ``out``, from its config.json."""
    try:
        cfg = json.loads((out / RUN_CONFIG).read_text())
    except (OSError, ValueError) as error:
        raise NotImportable(f"{out} holds no trained run ({RUN_CONFIG}: {error})") from None
    run = {field: cfg.get(key) for field, key in FIELDS.items()}
    run = {k: v for k, v in run.items() if v not in (None, "")}
    run["seeds"] = [int(cfg.get("seed") or 0)]
    if name:
        run["name"] = name
    return run


def ending(out: Path) -> tuple[str, int | None]:
    """(status, exit code) from the trainer's last ``trainer_finished`` event."""
    code: int | None = None
    finished = False

    def take(line: bytes, _offset: int) -> int:
        nonlocal code, finished
        event = json.loads(line)
        if event.get("kind") == "trainer_finished":
            finished, code = True, event.get("payload", {}).get("exit_code")
        return 1

    if (out / EVENTS_FILE).exists():
        read_lines(out / EVENTS_FILE, 0, take)
    if not finished:
        return "cancelled", None
    return ("succeeded" if code == 0 else "failed"), code


def prompt_text(out: Path, run: dict[str, Any], cfg_prompt_file: str) -> dict[str, str] | None:
    """The text the run's labels were made with, or None when it has none."""
    sha = _labels_sha(out)
    if sha is None:
        return None
    if cfg_prompt_file:
        spec = load_prompt_file(Path(cfg_prompt_file))
    else:
        spec = PromptSpec.shipped(run.get("goal", "default"), prompt_kind(run["method"]))
    if spec.sha256 != sha:
        where = cfg_prompt_file or f"the shipped {spec.kind} prompt of goal {spec.goal!r}"
        raise NotImportable(
            f"the labels were made with prompt sha256 {sha[:12]}..., not the text of {where}; "
            "that text is not at hand, so its labels cannot be stored against it"
        )
    return {"system_prompt": spec.system_prompt, "template": spec.template}


def _labels_sha(out: Path) -> str | None:
    found: list[str] = []

    def take(line: bytes, _offset: int) -> int:
        record = json.loads(line)
        if not found and record.get("status") != "rejected":
            found.append(record["prompt_sha256"])
        return 1

    if (out / LABELS_FILE).exists():
        read_lines(out / LABELS_FILE, 0, take)
    return found[0] if found else None


def import_dir(args: argparse.Namespace) -> int:
    out: Path = args.dir.resolve()
    try:
        run = run_spec(out, args.name)
        cfg = json.loads((out / RUN_CONFIG).read_text())
        prompt = prompt_text(out, run, cfg.get("oni_prompt_file") or "")
        token = read_token(args.token_file)
    except (NotImportable, ValueError, OSError) as error:
        print(f"oni import: error: {error}", file=sys.stderr)
        return 2
    status, exit_code = ending(out)
    body = {"run": run, "status": status, "exit_code": exit_code, "prompt": prompt,
            "path": None if args.records_only else str(out)}  # fmt: skip
    url = args.url.rstrip("/")
    try:
        response = httpx.post(
            f"{url}/api/runs/import", json=body, timeout=600,
            headers={"Authorization": f"Bearer {token}"},
        )  # fmt: skip
    except httpx.HTTPError as error:
        print(f"oni import: error: backend {url} unreachable: {error}", file=sys.stderr)
        return 1
    if response.status_code != 201:
        print(f"oni import: error: the backend refused the run (HTTP {response.status_code}): "
              f"{response.text[:2000]}", file=sys.stderr)  # fmt: skip
        return 1
    imported = response.json()
    run_id = imported["run"]["id"]
    _say(f"{out} is run {run_id} ({status}; files {imported['files']}"
        f"{', a new prompt version' if imported['prompt_version_created'] else ''})")  # fmt: skip
    return _ship(out, url, run_id, imported["token"], args.timeout_s)


def _ship(out: Path, url: str, run_id: int, secret: str, timeout_s: float) -> int:
    # The run token lives in a private file only while the records go out.
    fd, token_file = tempfile.mkstemp(prefix=f"oni-import-{run_id}-", suffix=".token")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(secret + "\n")
        reporter = Reporter(
            out, BackendLink(url, run_id, token_file), state_file=import_state_file(run_id)
        )  # fmt: skip
        try:
            acknowledged = reporter.replay(timeout_s)
        finally:
            reporter.client.close()
    finally:
        os.unlink(token_file)
    if acknowledged and not reporter.batches_rejected:
        _say(f"run {run_id}: every record stored ({reporter.batches_sent} batches): "
            f"{url}/#/runs/{run_id}")  # fmt: skip
        return 0
    _say(f"run {run_id}: not every record was stored; see the lines above")
    return 1


def _say(message: str) -> None:
    print(f"oni import: {message}", flush=True)
