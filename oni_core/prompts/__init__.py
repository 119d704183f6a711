"""The paper's prompts (appendix B), shipped verbatim: seed data for the backend and the prompts a
standalone trainer uses when no backend pins a version."""

import hashlib
from importlib import resources


def shipped(name: str) -> str:
    """Text of ``<name>.txt`` in this package, e.g. ``system`` or ``label_default``."""
    return resources.files(__name__).joinpath(f"{name}.txt").read_text()


def prompt_sha256(system_prompt: str, template: str) -> str:
    """Identifies a prompt's exact text, so records of different prompt texts never mix (the
    ``prompt_sha256`` of every label the annotator writes)."""
    return hashlib.sha256(f"{system_prompt}\0{template}".encode()).hexdigest()
