"""How ONI-classification draws a training batch, by name. Light (no torch), so the trainer's
option table can name the samplings without loading the reward model (classification.py uses
them and says why there are more than the authors' one)."""

# The share of each training batch drawn by the captions' occurrences in the experience; the
# rest is drawn uniformly over the labelled captions (one row per caption, the authors' loader).
SAMPLINGS = {"captions": 0.0, "mixed": 0.5, "occurrences": 1.0}
# Ours, not the authors' (captions): drawn uniformly the blank message is one row in thousands and
# the model pays it (docs/trainer.md's departures; measured in docs/benchmarks.md).
DEFAULT_SAMPLING = "mixed"
