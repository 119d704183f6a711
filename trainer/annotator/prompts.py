"""Turning a pinned prompt version and a caption into what the LLM server receives.

``/v1/chat/completions`` takes messages and the server applies the model's chat template.
``/v1/completions`` takes raw text, so the template is applied here; that is what lets the
``score`` mode end the prompt inside the assistant's turn, right after ``<label>``.
"""

from dataclasses import dataclass

from oni_core.prompts import prompt_sha256, shipped
from oni_core.templates import render

Message = dict[str, str]


@dataclass(frozen=True)
class PromptSpec:
    """One prompt version: ``id`` is its row in SQL, None for the shipped text standalone."""

    goal: str
    kind: str  # "label" (one caption) or "pair"
    system_prompt: str
    template: str
    id: int | None = None

    @classmethod
    def shipped(cls, goal: str, kind: str) -> "PromptSpec":
        try:
            template = shipped(f"{kind}_{goal}")
        except FileNotFoundError:
            raise ValueError(f"no shipped {kind} prompt for goal {goal!r}") from None
        return cls(goal=goal, kind=kind, system_prompt=shipped("system"), template=template)

    @property
    def sha256(self) -> str:
        """Identifies the exact text, so records of different prompt texts never mix."""
        return prompt_sha256(self.system_prompt, self.template)

    def messages(self, **values: str) -> list[Message]:
        return [
            {"role": "system", "content": self.system_prompt},
            {"role": "user", "content": render(self.template, values)},
        ]


@dataclass(frozen=True)
class ChatFormat:
    """How a model's chat template wraps each turn; ``close`` ends any turn."""

    name: str
    open: dict[str, str]
    close: str

    def prompt(self, messages: list[Message], answer_prefix: str = "") -> str:
        """The conversation as raw text, ending in an open assistant turn."""
        turns = "".join(self.open[m["role"]] + m["content"] + self.close for m in messages)
        return turns + self.open["assistant"] + answer_prefix


CHAT_FORMATS = {
    # SmolLM2, Qwen and most small instruct models.
    "chatml": ChatFormat(
        name="chatml",
        open={r: f"<|im_start|>{r}\n" for r in ("system", "user", "assistant")},
        close="<|im_end|>\n",
    ),
    # Llama 3.x. No <|begin_of_text|>: the server's tokenizer adds BOS itself, and the reference
    # code's literal one became a double BOS.
    "llama3": ChatFormat(
        name="llama3",
        open={
            r: f"<|start_header_id|>{r}<|end_header_id|>\n\n"
            for r in ("system", "user", "assistant")
        },
        close="<|eot_id|>",
    ),
}


def chat_format_for(model: str, name: str = "auto") -> ChatFormat:
    if name != "auto":
        if name not in CHAT_FORMATS:
            raise ValueError(f"chat format must be auto or one of {sorted(CHAT_FORMATS)}")
        return CHAT_FORMATS[name]
    lowered = model.lower().replace("_", "-")
    return CHAT_FORMATS["llama3" if "llama-3" in lowered or "llama3" in lowered else "chatml"]
