"""The annotator's ``oni train`` options, declared once for both parsers that need them: the
user-facing CLI (``--llm-url``) and Sample Factory's config (``--oni_llm_url``), which is what
reaches the learner process."""

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trainer.annotator import EMBEDDED_LLM_MODEL, EMBEDDED_LLM_URL
from trainer.annotator.annotator import AnnotatorConfig
from trainer.annotator.prompts import CHAT_FORMATS
from trainer.annotator.queue import ORDERS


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
    return AnnotatorConfig(**{o.name: getattr(cfg, f"oni_llm_{o.name}") for o in OPTIONS})


def sink_path(cfg: Any) -> Path:
    return Path(cfg.train_dir) / "labels.jsonl"
