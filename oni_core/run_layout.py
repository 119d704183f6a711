"""The names of a run directory's files, each held once: what writes each file and what reads it.

A run the backend launches lives in ``ONI_DATA_DIR/runs/<id>/``, the backend's run directory,
and the trainer writes everything of its own under ``TRAINER_OUT`` there (its ``--out``). A
standalone ``oni train --out DIR`` writes the same ``DIR`` and nothing around it; ``oni import``
copies such a ``DIR`` into a new run directory's ``TRAINER_OUT``::

    runs/<id>/                       the backend's run directory (backend/services/jobs.py)
    ├── run-token                    TOKEN_FILE: jobs.prepare_job (0600) -> trainer's reporter
    │                                (--report-token-file); never listed nor served
    ├── llm-api-key                  LLM_KEY_FILE: jobs.prepare_job (0600), runs on the backend's
    │                                LLM server -> annotator (--llm-api-key-file); never served
    ├── prompt.json                  PROMPT_FILE: jobs.prepare_job, the pinned prompt version ->
    │                                annotator (--prompt-file)
    ├── train.log                    LOG_FILE: the scheduler's job output (trainer, LLM server)
    │                                -> supervisor (failure reason), GET /api/runs/{id}/log
    ├── exit_code, job.pid           EXIT_CODE_FILE, PID_FILE: the local scheduler, for itself
    ├── slurm.sbatch                 SLURM_SCRIPT_FILE: the Slurm scheduler's batch script
    └── train/                       TRAINER_OUT: the trainer's --out, i.e. DIR below

    DIR/                             what `oni train --out DIR` writes
    ├── run/                         EXPERIMENT: Sample Factory's experiment directory
    │   ├── config.json              CONFIG_FILE: Sample Factory -> resume, oni eval, oni import,
    │   │                            the backend's import (is DIR a trained run?)
    │   ├── checkpoint_p0/           checkpoint_glob(): the learner ->
    │   │   └── checkpoint_<train step>_<env steps>.pth   resume, oni eval, the backend's resume
    │   └── .summary/, sf_log.txt    Sample Factory's TensorBoard summaries and log
    ├── metrics.jsonl                METRICS_FILE: MetricsRecorder (trainer/observers.py)
    ├── labels.jsonl                 LABELS_FILE: the annotator's sink -> oni import (its prompt)
    ├── captions.jsonl               CAPTIONS_FILE: the learner hook's caption counts
    ├── events.jsonl                 EVENTS_FILE: append_event (main and annotator processes)
    │                                -> oni import (how the run ended)
    ├── reporter.json                REPORTER_STATE_FILE: the reporter's acknowledged offsets
    ├── reporter-import-<id>.json    import_state_file(): the same, for `oni import`'s backend
    ├── reporter-rejected.jsonl      REJECTED_FILE: batches the backend refused as malformed
    └── traces/                      TRACES_DIR: episode traces (files: trainer/traces/store.py)
        │                            rollout workers and oni eval -> the backend's episode viewer
        └── ttyrec/                  TTYREC_DIR: `oni eval --ttyrec`'s NLE recordings

The four ``.jsonl`` records (SPOOL_FILES) are the reporter's spool: it ships their new lines to
the backend's ingest API (docs/reporting.md).

Both sides' names are here, the backend-only ones too: the trainer reads the token, key and
prompt files (by the paths its command line gives), the dashboard lists and serves the files of
both levels as one tree, and the backend reads the trainer's (config, checkpoints, traces). What
is inside a trace, and Sample Factory's and TensorBoard's own names, stay with their owners.

Standard library only: oni_core imports neither side nor a heavy library (pyproject.toml).
"""

# The backend's run directory.
TRAINER_OUT = "train"
TOKEN_FILE = "run-token"
LLM_KEY_FILE = "llm-api-key"
PROMPT_FILE = "prompt.json"
LOG_FILE = "train.log"
EXIT_CODE_FILE = "exit_code"
PID_FILE = "job.pid"
SLURM_SCRIPT_FILE = "slurm.sbatch"

# The trainer's --out.
EXPERIMENT = "run"
CONFIG_FILE = "config.json"
RUN_CONFIG = f"{EXPERIMENT}/{CONFIG_FILE}"  # Sample Factory's config, under --out
METRICS_FILE = "metrics.jsonl"
LABELS_FILE = "labels.jsonl"
CAPTIONS_FILE = "captions.jsonl"
EVENTS_FILE = "events.jsonl"
# Shipped in this order: events first, so a run's timeline starts with its start.
SPOOL_FILES = (EVENTS_FILE, LABELS_FILE, CAPTIONS_FILE, METRICS_FILE)
REPORTER_STATE_FILE = "reporter.json"
REJECTED_FILE = "reporter-rejected.jsonl"
TRACES_DIR = "traces"
TTYREC_DIR = "ttyrec"


def import_state_file(run_id: int) -> str:
    """The reporter's offsets for ``oni import``'s backend, where the import is run ``run_id``."""
    return f"reporter-import-{run_id}.json"


def checkpoint_glob(policy: int | str = "*") -> str:
    """Sample Factory's checkpoints of one policy (all policies by default), a glob under
    ``EXPERIMENT``: ``checkpoint_p<policy>/checkpoint_<train step>_<env steps>.pth``."""
    return f"checkpoint_p{policy}/checkpoint_*_*.pth"
