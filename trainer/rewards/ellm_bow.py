"""ELLM-BoW (paper §4, appendix "Implementation Details for ELLM-BoW"): cosine to a goal string.

    embed(c)  = sum_i x(w_i)          over the words w_1..w_m of c not in STOP_WORDS
    r_int(c)  = embed(c) . embed(g) / (||embed(c)|| ||embed(g)||)
    r_int(c)  = 0                     if no such word has a vector (the empty caption)

g is one of GOALS. The cosine is used raw, in [-1, 1]: the paper's equation has no threshold and
no clipping (unlike the original ELLM's similarity threshold). The episodic 1 / N(c)^z of the same
equation is applied by the learner (trainer/rewards/composite.py), not here.

x(w) is the word's row of the token-embedding table (trainer/rewards/embeddings.py: the paper's
FastText vectors cannot be fetched here). A word missing from the vocab gets the mean of its
WordPiece pieces, so it still counts as one word, as FastText's subword vector would; a word with
no split (BERT's [UNK]) is skipped.

Unlike the paper, which sums every word, STOP_WORDS are dropped. In this table the function words
dominate the sum (the goal strings are full of them), and the raw cosine then ranks "It's a wall."
above "You see here 12 gold pieces." for the gold goal; without them the ranking is the sensible
one. Words that carry game meaning ("down", "up", "not", "never") are kept.
No LLM is asked anything, so nothing is offered to the annotator.
"""

import numpy as np

from trainer.rewards.embeddings import (
    TokenEmbeddings,
    load_token_embeddings,
    split_words,
    wordpiece_ids,
)
from trainer.rewards.table import LabelTable

# Appendix "Prompt used for ELLM-BoW", verbatim; default is the goal sentence of the ONI prompts.
GOALS: dict[str, str] = {
    "default": (
        "Prefer agents that maximize the score in the game, for instance by killing monsters, "
        "collecting gold or going down the stairs in the dungeon."
    ),
    "combat": (
        "Prefer agents that engage in combat, for instance by killing monsters. But never prefer "
        "agents that collect ANY gold or that go down the dungeon."
    ),
    "gold": (
        "Prefer agents that maximize their gold. But never prefer agents that maximize the score "
        "in other ways (e.g., by engaging in combat or killing monsters) or that go down the "
        "dungeon."
    ),
}

# Closed-class words only, plus the pieces split_words leaves of contractions ("it's") and "e.g.".
_STOP_WORDS = """
    a an the i me my mine myself you your yours yourself he him his himself she her hers herself
    it its itself we us our ours ourselves they them their theirs themselves this that these those
    am is are was were be been being have has had having do does did doing will would shall should
    can could may might must and or but if so as than then of to in on at by for with from into
    onto about here there what which who whom whose s t d ll m re ve e g
"""
STOP_WORDS: frozenset[str] = frozenset(_STOP_WORDS.split())

# Captions repeat heavily but their set is unbounded; the cached value is recomputable.
CACHE_LIMIT = 100_000


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    """a . b / (|a| |b|); 0 where either vector is zero (no word had a vector)."""
    norms = float(np.linalg.norm(a)) * float(np.linalg.norm(b))
    return float(np.dot(a, b)) / norms if norms > 0.0 else 0.0


def bag_of_words(text: str, table: TokenEmbeddings) -> tuple[np.ndarray, int, int, int]:
    """embed(text), and how many content words it had, how many were split into pieces, skipped."""
    ids: list[int] = []
    weights: list[float] = []
    n_pieced = n_skipped = 0
    words = [w for w in split_words(text) if w not in STOP_WORDS]
    for word in words:
        whole = table.vocab.get(word)
        if whole is not None:
            ids.append(whole)
            weights.append(1.0)
            continue
        n_pieced += 1
        pieces = wordpiece_ids(word, table.vocab)
        if pieces is None:
            n_skipped += 1
            continue
        ids.extend(pieces)
        weights.extend([1.0 / len(pieces)] * len(pieces))
    dim = table.vectors.shape[1]
    if not ids:
        return np.zeros(dim, dtype=np.float32), len(words), n_pieced, n_skipped
    vector = np.asarray(weights, dtype=np.float32) @ table.vectors[ids]
    return vector, len(words), n_pieced, n_skipped


class EllmBowReward(LabelTable):
    name = "ellm_bow"

    def __init__(self, goal: str = "default") -> None:
        super().__init__()
        if goal not in GOALS:
            raise ValueError(f"unknown ELLM-BoW goal {goal!r}; known goals: {sorted(GOALS)}")
        self.goal = goal
        self._table = load_token_embeddings()
        self._goal_vector, _, _, _ = bag_of_words(GOALS[goal], self._table)
        # The goal is fixed, so the reward itself is cached: 4 bytes a caption, not 384 floats.
        self._cache: dict[str, float] = {}
        self._words = self._pieced = self._skipped = 0

    def _reward(self, caption: str) -> float:
        cached = self._cache.get(caption)
        if cached is not None:
            return cached
        vector, n_words, n_pieced, n_skipped = bag_of_words(caption, self._table)
        self._words += n_words
        self._pieced += n_pieced
        self._skipped += n_skipped
        value = cosine(vector, self._goal_vector)
        if len(self._cache) >= CACHE_LIMIT:
            self._cache.clear()
        self._cache[caption] = value
        return value

    def rewards(self, captions: list[str], occurrences: np.ndarray | None = None) -> np.ndarray:
        return np.array([self._reward(c) for c in captions], dtype=np.float32)

    def wants_annotation(self, caption: str) -> bool:
        return False

    def stats(self) -> dict[str, float]:
        # Word fractions are over the captions embedded so far (cache misses), not per step.
        words = max(self._words, 1)
        return {
            **super().stats(),
            "oni_bow_unknown_word_fraction": self._pieced / words,
            "oni_bow_skipped_word_fraction": self._skipped / words,
            "oni_bow_cache_size": float(len(self._cache)),
        }
