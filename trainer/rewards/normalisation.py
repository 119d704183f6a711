"""How ranking and Motif turn a Bradley-Terry score into a reward: z = (r - mu) / sigma, paid
above nu. Light (numpy only), so the trainer's option table can name the normalisations without
loading torch."""

from dataclasses import dataclass

import numpy as np

# Whose scores ONI-ranking's mu and sigma are taken of (ranking.py says what each means).
NORMALISATIONS = ("experience", "running")


@dataclass
class RunningMeanStd:
    """Mean and (population) std of all values seen, by the parallel form of Welford's update."""

    count: float = 0.0
    mean: float = 0.0
    m2: float = 0.0

    def update(self, values: np.ndarray, weights: np.ndarray | None = None) -> None:
        """Take in ``values``, each counted ``weights`` times (default once)."""
        w = np.ones_like(values, dtype=np.float64) if weights is None else weights.astype(float)
        n = float(w.sum())
        if n == 0:
            return
        batch_mean = float((w * values).sum() / n)
        total = self.count + n
        delta = batch_mean - self.mean
        self.m2 += float((w * (values - batch_mean) ** 2).sum()) + delta**2 * self.count * n / total
        self.mean += delta * n / total
        self.count = total

    @property
    def std(self) -> float:
        # The epsilon keeps z finite while every score seen is the same.
        return float(np.sqrt(self.m2 / max(self.count, 1.0) + 1e-8))


def ranking_reward(scores: np.ndarray, statistics: RunningMeanStd, nu: float) -> np.ndarray:
    z = (scores - statistics.mean) / statistics.std
    return np.where(z > nu, z, 0.0).astype(np.float32)
