"""How two prompt versions differ: unified diffs of their texts, and their metadata."""

from backend.schemas.common import Schema
from backend.schemas.prompts import PromptVersionOut


class PromptDiff(Schema):
    version: PromptVersionOut
    against: PromptVersionOut
    # Any two versions may be compared; these say whether they annotate the same thing.
    same_goal: bool
    same_kind: bool
    # difflib.unified_diff lines from ``against`` to ``version``; empty when the texts are equal.
    system_prompt_diff: list[str]
    template_diff: list[str]
