"""The annotator's and the backend reporting's ``oni train`` options (see trainer/options.py),
and how the learner process turns its config back into an ``AnnotatorConfig``."""

import json
import os
from pathlib import Path
from typing import Any

from oni_core.run_layout import LABELS_FILE
from trainer.annotator import EMBEDDED_LLM_MODEL, EMBEDDED_LLM_URL, LLM_API_KEY_ENV
from trainer.annotator.annotator import AnnotatorConfig
from trainer.annotator.prompts import CHAT_FORMATS, PromptSpec
from trainer.annotator.queue import ORDERS
from trainer.options import Option
from trainer.reporter.client import BackendLink

ANNOTATOR_OPTIONS = (
    Option("llm_url", str, EMBEDDED_LLM_URL, "OpenAI-compatible base URL of the LLM server",
           env="ONI_LLM_URL"),
    Option("llm_model", str, EMBEDDED_LLM_MODEL, "model name the server serves",
           env="ONI_LLM_MODEL"),
    Option("llm_goal", str, "default", "goal whose shipped prompt labels captions"),
    Option("llm_mode", str, "generate", "generate: reasoning, then <label>", ("generate", "score")),
    Option("llm_endpoint", str, "completions", "API used in generate mode",
           ("completions", "chat")),
    Option("llm_batch_size", int, None, "prompts per request (default: 100 for vLLM, else 1)"),
    Option("llm_concurrency", int, 2, "requests in flight", launchable=True,
           title="LLM requests in flight", ge=1, le=256),
    Option("llm_order", str, "lifo", "which queued captions go first", ORDERS,
           flag="--annotation-order"),
    Option("llm_queue_size", int, 10_000, "captions kept waiting; the oldest are dropped",
           flag="--annotation-queue-size"),
    Option("llm_pairs_per_batch", int, 10, "preference pairs drawn per learner batch (ranking): "
           "the authors' pacing; the scripted source draws as many", flag="--pairs-per-batch",
           ge=1),
    Option("llm_max_tokens", int, 4096, "generation limit per answer"),
    Option("llm_timeout_s", float, 120.0, "seconds before a request is given up and retried"),
    Option("llm_chat_format", str, "auto", "template for /v1/completions",
           ("auto", *CHAT_FORMATS)),
    Option("llm_api_key_file", Path, None, "file holding the LLM server's API key (never on the "
           "command line); default: $ONI_LLM_API_KEY", metavar="PATH"),
)  # fmt: skip

REPORTING_OPTIONS = (
    Option("report_url", str, None, "backend base URL, e.g. http://127.0.0.1:8000: ship metrics, "
           "labels and events there", metavar="URL"),
    Option("run_id", int, None, "the run's id in the backend"),
    Option("report_token_file", Path, None, "file holding the run's token (never on the command "
           "line or in the environment)", metavar="PATH"),
    Option("prompt_file", Path, None, 'the run\'s pinned prompt version: JSON {"id", "goal", '
           '"kind", "system_prompt", "template"} (default: the shipped prompt of --llm-goal)',
           metavar="PATH"),
    Option("warm_start", bool, False, "first load every SQL label of the prompt version and model "
           "(off: the paper's setup)"),
)  # fmt: skip


def annotator_config(cfg: Any) -> AnnotatorConfig:
    settings = (o for o in ANNOTATOR_OPTIONS if o.name != "llm_api_key_file")
    return AnnotatorConfig(
        **{o.name.removeprefix("llm_"): getattr(cfg, o.sf_name) for o in settings},
        api_key=read_api_key(cfg.oni_llm_api_key_file),
        run_id=cfg.oni_run_id,
        prompt=load_prompt_file(Path(cfg.oni_prompt_file)) if cfg.oni_prompt_file else None,
        backend=backend_link(cfg),
    )


def read_api_key(path: str | None) -> str | None:
    """The LLM server's API key: from ``path`` (``--llm-api-key-file``), else $ONI_LLM_API_KEY,
    else None. Only the file's name reaches Sample Factory's config (config.json, the command
    line): the key itself stays in the annotator's memory. Raises ValueError naming the file."""
    if not path:
        return os.environ.get(LLM_API_KEY_ENV) or None
    try:
        key = Path(path).read_text().strip()
    except OSError as error:
        raise ValueError(f"cannot read {path}: {error.strerror}") from None
    if not key:
        raise ValueError(f"{path} holds no key")
    return key


def backend_link(cfg: Any) -> BackendLink | None:
    """Where the run reports (``oni train --report-url``), or None for a standalone run."""
    if not cfg.oni_report_url:
        return None
    return BackendLink(
        url=cfg.oni_report_url,
        run_id=cfg.oni_run_id,
        token_file=cfg.oni_report_token_file,
        warm_start=cfg.oni_warm_start,
    )


def load_prompt_file(path: Path) -> PromptSpec:
    """A run's pinned prompt version, as the backend writes it for ``oni train --prompt-file``:
    JSON ``{"id", "goal", "kind", "system_prompt", "template"}``. Raises ValueError naming what
    is wrong."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None
    fields = {"id": int, "goal": str, "kind": str, "system_prompt": str, "template": str}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object with {sorted(fields)}")
    for name, kind in fields.items():
        if not isinstance(data.get(name), kind) or isinstance(data.get(name), bool):
            raise ValueError(f"{path}: {name!r} must be a {kind.__name__}")
    if data["kind"] not in ("label", "pair"):
        raise ValueError(f"{path}: 'kind' must be 'label' or 'pair', not {data['kind']!r}")
    return PromptSpec(**{name: data[name] for name in fields})


def sink_path(cfg: Any) -> Path:
    return Path(cfg.train_dir) / LABELS_FILE
