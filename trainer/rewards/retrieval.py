"""ONI-retrieval (paper §3.2): the LLM's label of a caption, looked up in a hash table.

    r_int(c) = y(c)  if c has been labelled (y in {0, 1}, or a soft label in [0, 1])
    r_int(c) = 0     otherwise

No model is trained; the reward covers exactly the captions the annotator has labelled so far.
A later label for the same caption (a human correction) replaces the earlier one.
"""

import numpy as np

from trainer.rewards.table import LabelTable


class RetrievalReward(LabelTable):
    name = "retrieval"

    def rewards(self, captions: list[str], occurrences: np.ndarray | None = None) -> np.ndarray:
        return np.array([self.table.get(c, 0.0) for c in captions], dtype=np.float32)
