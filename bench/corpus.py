"""The caption corpus of data/nethack_captions.tsv (data/README.md): real NetHack captions with
how many env steps each was visible, most frequent first. The one reader of the file, for the
benchmarks and the tests that draw captions from it."""

from pathlib import Path

CORPUS_TSV = Path(__file__).resolve().parents[1] / "data" / "nethack_captions.tsv"


def corpus_counts() -> dict[str, int]:
    """caption -> env steps it was visible, in the file's order (most frequent first); the
    empty caption (no message) among them."""
    lines = CORPUS_TSV.read_text(encoding="latin-1").splitlines()[1:]  # under a header
    return {caption: int(count) for count, caption in (line.split("\t", 1) for line in lines)}


def corpus_captions(non_empty: bool = False) -> list[str]:
    """The captions, most frequent first; ``non_empty`` leaves out the empty one."""
    return [c for c in corpus_counts() if c or not non_empty]
