"""Prompt templates: named placeholders, strict validation, plain substitution.

Never ``str.format``: captions are game text the agent produced and may contain braces; they are
inserted verbatim and never re-scanned, so a caption cannot inject a placeholder.
"""

import re

# The kinds of prompt and the parser each one's answers go through.
PROMPT_KINDS = {"label": "label_tag", "pair": "best_description"}

PLACEHOLDER = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")

# Which placeholders each kind of prompt must contain.
REQUIRED_PLACEHOLDERS: dict[str, tuple[str, ...]] = {
    "label": ("caption",),
    "pair": ("caption_1", "caption_2"),
}
assert set(REQUIRED_PLACEHOLDERS) == set(PROMPT_KINDS)


class TemplateError(ValueError):
    """A template that cannot be used; the message says what is wrong."""


def placeholders(template: str) -> list[str]:
    return PLACEHOLDER.findall(template)


def validate_template(template: str, kind: str) -> None:
    if kind not in REQUIRED_PLACEHOLDERS:
        raise TemplateError(f"unknown prompt kind {kind!r}; expected one of {list(PROMPT_KINDS)}")
    required = REQUIRED_PLACEHOLDERS[kind]
    found = placeholders(template)
    unknown = sorted(set(found) - set(required))
    if unknown:
        names = ", ".join("{" + n + "}" for n in unknown)
        allowed = ", ".join("{" + n + "}" for n in required)
        raise TemplateError(f"unknown placeholder {names}; a {kind} prompt allows only {allowed}")
    missing = [n for n in required if n not in found]
    if missing:
        names = ", ".join("{" + n + "}" for n in missing)
        raise TemplateError(f"missing placeholder {names}; a {kind} prompt needs it")


def render(template: str, values: dict[str, str]) -> str:
    def substitute(match: re.Match[str]) -> str:
        name = match.group(1)
        if name not in values:
            raise TemplateError(f"no value for placeholder {{{name}}}")
        return values[name]

    return PLACEHOLDER.sub(substitute, template)
