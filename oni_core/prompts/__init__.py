"""The paper's prompts (appendix B), shipped verbatim: seed data for the backend and the prompts a
standalone trainer uses when no backend pins a version."""

from importlib import resources


def shipped(name: str) -> str:
    """Text of ``<name>.txt`` in this package, e.g. ``system`` or ``label_default``."""
    return resources.files(__name__).joinpath(f"{name}.txt").read_text()
