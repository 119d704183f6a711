"""Strict parsing of LLM answers (paper appendix B formats).

The reference implementation took any "FOO" anywhere in the answer, including an echoed
"[FOO/BAR]", and turned unparseable answers into BAR. Here an answer parses only when its
``<label>`` tags (or ``best_description`` declarations) name exactly one choice; anything else
is ``None``, which the annotator records as a parse failure and never as a label.
"""

import math
import re

from oni_core.annotations import Preference

LABEL_VALUES = {"FOO": 1.0, "BAR": 0.0}

# "<label> FOO </label>", "<label>[BAR]</label>"; "[FOO/BAR]" names two choices and never matches.
_LABEL_TAG = re.compile(r"<label>\s*\[?\s*(FOO|BAR)\s*\]?\s*</label>", re.IGNORECASE)
# ("best_description": 1), best description: 2, "best_description": None
_BEST = re.compile(r"best[_ ]description\W{0,4}\s*(1|2|none)\b", re.IGNORECASE)

# Preference codes, as stored in pair_labels.preference.
TIE: Preference = 0
FIRST: Preference = 1
SECOND: Preference = 2
_PREFERENCES: dict[str, Preference] = {"1": FIRST, "2": SECOND, "none": TIE}

LABEL_FOLLOW_UP = (
    "So, which label is it? Please respond by saying <label> FOO </label> or <label> BAR </label>."
)
PAIR_FOLLOW_UP = (
    'So, which one is the best? Please respond by saying ("best_description": 1), '
    '("best_description": 2), or ("best_description": None).'
)


def parse_label(text: str) -> float | None:
    """1.0 for FOO, 0.0 for BAR, None when the tags are missing or disagree."""
    found = {m.upper() for m in _LABEL_TAG.findall(text)}
    if len(found) != 1:
        return None
    return LABEL_VALUES[found.pop()]


def parse_preference(text: str) -> Preference | None:
    """FIRST, SECOND or TIE; None when no declaration is found or declarations disagree."""
    found = {_PREFERENCES[m.lower()] for m in _BEST.findall(text)}
    if len(found) != 1:
        return None
    return found.pop()


def soft_label(top_logprobs: dict[str, float]) -> float | None:
    """P(FOO) / (P(FOO) + P(BAR)) from the first answer token's top log-probabilities.

    A tokenizer may split the label ("F", "FO", " FOO"), so every candidate token that starts
    one of the labels counts towards it. None when neither label is among the candidates.
    """
    mass = dict.fromkeys(LABEL_VALUES, 0.0)
    for token, logprob in top_logprobs.items():
        piece = token.strip().lstrip("[").strip().upper()
        if not piece:
            continue
        for label in mass:
            if label.startswith(piece):
                mass[label] += math.exp(logprob)
    total = mass["FOO"] + mass["BAR"]
    if total == 0.0:
        return None
    return mass["FOO"] / total
