"""What the backend and the trainer share, light enough for both: the wire records a trainer
writes and the backend ingests (annotations.py, on schema.py's base), the paper's prompts as
shipped (prompts/), how a template is filled (templates.py), the names of a run directory's
files (run_layout.py), and the paper's tasks and the policy presets as data (tasks.py,
presets.py). It imports neither side and no heavy library (an import-linter contract in
pyproject.toml)."""
