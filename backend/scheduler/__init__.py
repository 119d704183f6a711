"""Where runs execute: a local process per run, or a Slurm job (``base.Scheduler``)."""
