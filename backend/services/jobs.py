"""From a queued run to a scheduler job: the trainer command line and the files it reads.

The run's token and pinned prompt version go into files in its run directory, not the command
line or the environment: both of those end up in `ps`, logs and the stored Slurm script.
"""

import json
import os
import sys
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from backend.db.models import Run
from backend.scheduler.base import JobSpec, LLMServerSpec
from backend.services.tokens import create_token
from backend.settings import Settings, llm_key
from oni_core.run_layout import LLM_KEY_FILE, LOG_FILE, PROMPT_FILE, TOKEN_FILE, TRAINER_OUT
from trainer.annotator import LLM_API_KEY_ENV
from trainer.methods import LAUNCH_OPTIONS
from trainer.sf_args import argv_of

TRAINER = [sys.executable, "-m", "backend.cli", "train"]


def prepare_job(session: Session, run: Run, settings: Settings) -> JobSpec:
    """Write the run's token and prompt files and describe its job (adds the token row)."""
    assert run.run_dir is not None  # set at creation
    run_dir = Path(run.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    _token, secret = create_token(session, f"run-{run.id}", "run", run_id=run.id)
    _write_private(run_dir / TOKEN_FILE, secret)
    key = llm_key(settings)
    if key and _gets_llm_key(run, settings):
        _write_private(run_dir / LLM_KEY_FILE, key)
    version = run.prompt_version
    if version is not None:
        prompt = {
            "id": version.id, "goal": version.goal_name, "kind": version.kind,
            "system_prompt": version.system_prompt, "template": version.template,
        }  # fmt: skip
        (run_dir / PROMPT_FILE).write_text(json.dumps(prompt, indent=2))
    llm_server = _llm_server(run, settings)
    return JobSpec(
        run_id=run.id,
        run_dir=run_dir,
        command=trainer_command(run, settings, llm_url=None if llm_server else run.llm_url),
        log_path=run_dir / LOG_FILE,
        # The key reaches a trainer only as its file (above): not through an inherited variable,
        # which the annotator would read for a run on a server the key is not for.
        env={"OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1", LLM_API_KEY_ENV: ""},
        llm_server=llm_server,
    )


def trainer_command(run: Run, settings: Settings, llm_url: str | None) -> list[str]:
    c = run.config
    run_dir = Path(run.run_dir or ".")
    command = [
        *TRAINER,
        "--out", str(run_dir / TRAINER_OUT),
        "--task", run.task,
        "--method", run.method,
        "--seed", str(run.seed),
        "--steps", str(c["steps"]),
        "--preset", c["preset"],
        "--device", c["device"],
        "--label-source", c["label_source"],
        "--llm-model", run.llm_model or settings.llm_model,
        "--llm-mode", c["llm_mode"],
        "--llm-goal", c["goal"],
        "--report-url", settings.resolved_public_url,
        "--run-id", str(run.id),
        "--report-token-file", str(run_dir / TOKEN_FILE),
    ]  # fmt: skip
    optional = {
        "--beta": c.get("beta"),
        "--ext-coeff": c.get("ext_coeff"),  # absent from runs made before the field
        "--workers": c.get("workers"),
        "--max-episode-steps": c.get("max_episode_steps"),
        "--save-every-sec": c.get("save_every_sec"),  # absent from runs made before the field
        "--llm-url": llm_url,
        "--llm-max-tokens": c.get("llm_max_tokens"),
        "--motif-model": c.get("motif_model"),
    }
    for flag, value in optional.items():
        if value is not None:
            command += [flag, str(value)]
    if settings.llm_api_key and _gets_llm_key(run, settings):
        command += ["--llm-api-key-file", str(run_dir / LLM_KEY_FILE)]
    if run.prompt_version_id is not None:
        command += ["--prompt-file", str(run_dir / PROMPT_FILE)]
    command += launch_flags(c)
    if run.warm_start:
        command.append("--warm-start")
    # Sample Factory's own flags last, as `oni train` takes them (absent from older runs).
    return command + argv_of(c.get("sf_args") or {})


def launch_flags(config: dict[str, Any]) -> list[str]:
    """The flags of the trainer's launchable options (trainer/methods.py) a run's config sets. An
    option absent from a run made before it was launchable, or None, is the trainer's default."""
    flags: list[str] = []
    for option in LAUNCH_OPTIONS:
        value = config.get(option.name)
        if value is None:
            continue
        if option.type is bool:
            flags += [option.cli_flag] if value != option.default else []
        else:
            flags += [option.cli_flag, str(value)]
    return flags


def _gets_llm_key(run: Run, settings: Settings) -> bool:
    """Only runs on the backend's own LLM server: a run naming another URL would otherwise hand
    the key to a server of its launcher's choosing."""
    return run.config.get("label_source") == "llm" and run.llm_url == settings.llm_url


def _llm_server(run: Run, settings: Settings) -> LLMServerSpec | None:
    """Slurm runs without an LLM URL get their own vLLM server (the paper's two-node layout)."""
    if run.scheduler != "slurm" or run.llm_url or settings.slurm_llm_model_path is None:
        return None
    port = settings.slurm_llm_port
    command = [
        settings.vllm_bin, "serve", settings.slurm_llm_model_path, "--port", str(port),
        "--served-model-name", run.llm_model or settings.llm_model,
    ]  # fmt: skip
    return LLMServerSpec(command=command, port=port, gpus=settings.slurm_llm_gpus)


def _write_private(path: Path, text: str) -> None:
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)
