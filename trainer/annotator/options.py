"""The annotator's ``oni train`` options, declared once for both parsers that need them: the
user-facing CLI (``--llm-url``) and Sample Factory's config (``--oni_llm_url``), which is what
reaches the learner process."""

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trainer.annotator import EMBEDDED_LLM_MODEL, EMBEDDED_LLM_URL
from trainer.annotator.annotator import AnnotatorConfig
from trainer.annotator.prompts import CHAT_FORMATS, PromptSpec
from trainer.annotator.queue import ORDERS
from trainer.reporter.client import BackendLink


@dataclass(frozen=True)
class Option:
    name: str  # AnnotatorConfig field
    type: type
    default: Any
    help: str
    choices: tuple[str, ...] | None = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")


OPTIONS = (
    Option("url", str, EMBEDDED_LLM_URL, "OpenAI-compatible base URL of the LLM server"),
    Option("model", str, EMBEDDED_LLM_MODEL, "model name the server serves"),
    Option("goal", str, "default", "goal whose shipped prompt labels captions"),
    Option("mode", str, "generate", "generate: reasoning, then <label>", ("generate", "score")),
    Option("endpoint", str, "completions", "API used in generate mode", ("completions", "chat")),
    Option("batch_size", int, None, "prompts per request (default: 100 for vLLM, else 1)"),
    Option("concurrency", int, 2, "requests in flight"),
    Option("order", str, "lifo", "which queued captions go first", ORDERS),
    Option("queue_size", int, 10_000, "captions kept waiting; the oldest are dropped"),
    Option("max_tokens", int, 4096, "generation limit per answer"),
    Option("timeout_s", float, 120.0, "seconds before a request is given up and retried"),
    Option("chat_format", str, "auto", "template for /v1/completions", ("auto", *CHAT_FORMATS)),
)  # fmt: skip


def _cli_flag(option: Option) -> str:
    # The server's options read --llm-url, --llm-model; the queue's --annotation-order.
    prefix = "annotation" if option.name in ("order", "queue_size") else "llm"
    return f"--{prefix}-{option.name.replace('_', '-')}"


def add_cli_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("annotator (label source llm)")
    for option in OPTIONS:
        group.add_argument(
            _cli_flag(option),
            dest=f"llm_{option.name}",
            type=option.type,
            default=option.default,
            choices=option.choices,
            help=option.help,
        )


def add_sf_options(parser: argparse.ArgumentParser) -> None:
    for option in OPTIONS:
        parser.add_argument(
            f"--oni_llm_{option.name}", type=option.type, default=option.default,
            choices=option.choices,
        )  # fmt: skip


def sf_values(args: argparse.Namespace) -> dict[str, Any]:
    """CLI values as Sample Factory arguments (None means: keep the default)."""
    values = {f"oni_llm_{o.name}": getattr(args, f"llm_{o.name}") for o in OPTIONS}
    return {k: v for k, v in values.items() if v is not None}


def annotator_config(cfg: Any) -> AnnotatorConfig:
    return AnnotatorConfig(
        **{o.name: getattr(cfg, f"oni_llm_{o.name}") for o in OPTIONS},
        run_id=cfg.oni_run_id,
        prompt=load_prompt_file(Path(cfg.oni_prompt_file)) if cfg.oni_prompt_file else None,
        backend=backend_link(cfg),
    )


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
    return Path(cfg.train_dir) / "labels.jsonl"
