"""Runs as Slurm batch jobs: ``sbatch`` to start, ``squeue``/``scontrol``/``sacct`` to watch,
``scancel`` to stop.

A run with an LLM server of its own is a heterogeneous job (the paper's two-node layout):
component 0 serves the LLM on a GPU node, component 1 trains, and the trainer learns the server's
address when the job starts. Every job is ``--requeue``: after a preemption or a node failure
Slurm runs the same script again in the same run directory, and the trainer resumes from its
checkpoint there (Sample Factory's ``restart_behavior=resume``). docs/slurm.md shows a script.
"""

import re
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path

from backend.scheduler.base import JobSpec, JobState, JobStatus, SchedulerError, job_name
from oni_core.run_layout import SLURM_SCRIPT_FILE

# Slurm's job states (squeue %T, scontrol JobState, the first word of sacct State).
_STATUS: dict[str, JobStatus] = {
    **dict.fromkeys(
        ["PENDING", "CONFIGURING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "RESV_DEL_HOLD"],
        "pending",
    ),
    # Suspended, stopped or resizing jobs have started and will go on: still running for a run.
    **dict.fromkeys(
        ["RUNNING", "COMPLETING", "SUSPENDED", "STOPPED", "SIGNALING", "STAGE_OUT", "RESIZING"],
        "running",
    ),
    "COMPLETED": "succeeded",
    "CANCELLED": "cancelled",
    "REVOKED": "cancelled",  # a federation sibling that another cluster started
    # A preempted job that Slurm requeues shows REQUEUED/PENDING instead; PREEMPTED is final.
    **dict.fromkeys(
        [
            "FAILED",
            "TIMEOUT",
            "NODE_FAIL",
            "OUT_OF_MEMORY",
            "BOOT_FAIL",
            "DEADLINE",
            "PREEMPTED",
            "SPECIAL_EXIT",
        ],
        "failed",
    ),  # fmt: skip
}
_FINAL: set[JobStatus] = {"succeeded", "failed", "cancelled"}
# `squeue --states` for find(): the jobs that still hold or wait for resources.
_LIVE_STATES = ",".join(s for s, status in _STATUS.items() if status in ("pending", "running"))
_ENV_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_JOB_ID = re.compile(r"\d+")
# squeue/scancel/scontrol say this for an id the controller no longer (or never) knew.
_UNKNOWN_ID = "Invalid job id"


@dataclass(frozen=True)
class SlurmConfig:
    partition: str | None = None  # None: the cluster's default partition
    time_limit: str = "24:00:00"  # sbatch --time, per component
    trainer_cpus: int = 8
    trainer_gpus: int = 0  # 0: a CPU trainer (the LLM component's GPUs are LLMServerSpec.gpus)
    llm_cpus: int = 4  # vLLM's tokenizer and scheduler want a few cores beside its GPUs
    # Added to every component's #SBATCH lines, e.g. ("--account=rl", "--mem=64G").
    extra_args: tuple[str, ...] = ()
    bin_dir: Path | None = None  # where sbatch & co. live when they are not on PATH
    command_timeout_s: float = 30.0  # a slurmctld that does not answer must not hang the backend


@dataclass(frozen=True)
class _Component:
    """One job record: a plain job, or one component of a heterogeneous job."""

    offset: int  # 0 for the leader (and for a plain job)
    state: str
    exit_code: int | None = None
    restarts: int = 0
    reason: str | None = None


class SlurmScheduler:
    name = "slurm"

    def __init__(self, config: SlurmConfig) -> None:
        self.config = config

    # -- the batch script -------------------------------------------------------------------

    def script(self, job: JobSpec) -> str:
        job_wide = [
            f"--job-name={job.name}",
            # `%` starts a Slurm filename pattern (%j, %x): a literal one is written `%%`.
            f"--output={str(job.log_path).replace('%', '%%')}",
            "--open-mode=append",  # a requeued job adds to the log instead of wiping it
            "--requeue",
            f"--chdir={job.run_dir}",
        ]
        lines = [
            "#!/bin/bash",
            f"# ONI Lab run {job.run_id}, written by backend/scheduler/slurm.py. A requeued job",
            "# runs this again in the same directory; the trainer resumes from its checkpoint.",
        ]
        trainer = self._resources(self.config.trainer_cpus, self.config.trainer_gpus)
        if job.llm_server is None:
            lines += _sbatch_lines(job_wide + trainer)
            lines += ["", *self._env(job), _START_BANNER]
            lines.append("exec " + self._srun([], self.config.trainer_cpus, job.command))
            return "\n".join(lines) + "\n"
        llm = job.llm_server
        lines += _sbatch_lines(job_wide + self._resources(self.config.llm_cpus, llm.gpus))
        lines += ["#SBATCH hetjob", *_sbatch_lines(trainer)]
        lines += ["", *self._env(job), _START_BANNER]
        scontrol = shlex.quote(self._bin("scontrol"))
        lines += [
            "# The LLM server's node, by the address Slurm itself uses to reach it.",
            f'llm_node=$({scontrol} show hostnames "$SLURM_JOB_NODELIST_HET_GROUP_0" | head -n1)',
            f'llm_host=$({scontrol} show node "$llm_node" '
            "| sed -n 's/.*NodeAddr=\\([^ ]*\\).*/\\1/p')",
            f'llm_url="http://${{llm_host:-$llm_node}}:{int(llm.port)}/v1"',
            self._srun(["--het-group=0"], self.config.llm_cpus, llm.command) + " &",
            "llm_step=$!",
            # The trainer waits for the server by itself (its annotator retries with backoff).
            self._srun(["--het-group=1"], self.config.trainer_cpus, job.command)
            + ' --llm-url "$llm_url"',
            "status=$?",
            'kill "$llm_step" 2>/dev/null',
            'wait "$llm_step" 2>/dev/null',
            'exit "$status"',
        ]
        return "\n".join(lines) + "\n"

    def _resources(self, cpus: int, gpus: int) -> list[str]:
        c = self.config
        options = [f"--partition={c.partition}"] if c.partition else []
        options += [f"--time={c.time_limit}", "--nodes=1", "--ntasks=1", f"--cpus-per-task={cpus}"]
        if gpus > 0:
            options.append(f"--gres=gpu:{gpus}")
        return options + list(c.extra_args)

    def _env(self, job: JobSpec) -> list[str]:
        for name in job.env:
            if not _ENV_NAME.fullmatch(name):
                raise SchedulerError(f"not an environment variable name: {name!r}")
        return [f"export {name}={shlex.quote(value)}" for name, value in job.env.items()]

    def _srun(self, options: list[str], cpus: int, command: list[str]) -> str:
        # Since Slurm 22.05 a step no longer inherits --cpus-per-task from sbatch: ask again, or
        # task/affinity and cgroups would pin the whole trainer to one core.
        argv = [self._bin("srun"), *options, "--ntasks=1", f"--cpus-per-task={cpus}", *command]
        return shlex.join(argv)  # quoted, newlines included: safe in the script's body

    def _bin(self, name: str) -> str:
        return str(self.config.bin_dir / name) if self.config.bin_dir else name

    # -- the scheduler protocol -------------------------------------------------------------

    def submit(self, job: JobSpec) -> str:
        text = self.script(job)
        job.run_dir.mkdir(parents=True, exist_ok=True)
        path = job.run_dir / SLURM_SCRIPT_FILE
        path.write_text(text)
        done = self._run("sbatch", "--parsable", str(path))
        if done.returncode != 0:
            raise SchedulerError(f"sbatch failed: {_said(done)}")
        # --parsable prints `id` or `id;cluster`; a heterogeneous job is known by its leader's id.
        scheduler_id = done.stdout.strip().split(";")[0]
        if not _JOB_ID.fullmatch(scheduler_id):
            raise SchedulerError(f"sbatch answered no job id: {done.stdout.strip()!r}")
        return scheduler_id

    def state(self, scheduler_id: str, run_dir: Path) -> JobState:
        """squeue while the job is live, scontrol while the controller still remembers it
        (MinJobAge), sacct after that if the cluster keeps accounting; else "unknown"."""
        if not _JOB_ID.fullmatch(scheduler_id):
            return JobState("unknown", reason=f"not a Slurm job id: {scheduler_id!r}")
        for source in (self._squeue, self._scontrol, self._sacct):
            components = source(scheduler_id)
            if components:
                return _combine(components)
        return JobState("unknown", reason=f"Slurm no longer knows job {scheduler_id}")

    def cancel(self, scheduler_id: str) -> None:
        if not _JOB_ID.fullmatch(scheduler_id):
            raise SchedulerError(f"not a Slurm job id: {scheduler_id!r}")
        done = self._run("scancel", scheduler_id)
        said = _said(done)
        if done.returncode != 0 and _UNKNOWN_ID not in said and "already complet" not in said:
            raise SchedulerError(f"scancel failed: {said}")

    def find(self, run_id: int, run_dir: Path) -> str | None:
        done = self._run(
            "squeue", "-h", f"--name={job_name(run_id)}", f"--states={_LIVE_STATES}",
            "-O", "JobID:|,HetJobID:|",
        )  # fmt: skip
        if done.returncode != 0:
            raise SchedulerError(f"squeue failed: {_said(done)}")
        ids = set()
        for line in done.stdout.splitlines():
            job_id, het_id = (line.split("|") + ["", ""])[:2]
            leader = het_id.strip() if _JOB_ID.fullmatch(het_id.strip()) else job_id.strip()
            if _JOB_ID.fullmatch(leader):
                ids.add(int(leader))
        return str(max(ids)) if ids else None

    # -- state sources ----------------------------------------------------------------------

    def _squeue(self, scheduler_id: str) -> list[_Component]:
        # Without --states squeue lists live jobs only; finished ones carry no exit code here.
        done = self._run(
            "squeue", "-h", "-j", scheduler_id, "-O", "HetJobOffset:|,State:|,RestartCnt:|,Reason:|"
        )
        if done.returncode != 0:
            if _UNKNOWN_ID in _said(done):
                return []
            raise SchedulerError(f"squeue failed: {_said(done)}")
        components = []
        for line in done.stdout.splitlines():
            fields = [f.strip() for f in line.split("|")]
            if len(fields) < 4 or not fields[1]:
                continue
            offset, state, restarts, reason = fields[:4]
            components.append(
                _Component(
                    offset=int(offset) if offset.isdigit() else 0,
                    state=state,
                    restarts=int(restarts) if restarts.isdigit() else 0,
                    reason=reason,
                )
            )
        return components

    def _scontrol(self, scheduler_id: str) -> list[_Component]:
        done = self._run("scontrol", "show", "job", "-o", scheduler_id)
        if done.returncode != 0:
            if _UNKNOWN_ID in _said(done):
                return []
            raise SchedulerError(f"scontrol failed: {_said(done)}")
        components = []
        for line in done.stdout.splitlines():
            # One line per component, `Key=value` pairs. Paths (Command=, WorkDir=) may contain
            # spaces, so read each key by its first occurrence, which precedes them all.
            state = _field(line, "JobState")
            if state is None:
                continue
            offset = _field(line, "HetJobOffset")
            restarts = _field(line, "Restarts")
            components.append(
                _Component(
                    offset=int(offset) if offset and offset.isdigit() else 0,
                    state=state,
                    exit_code=_exit_code(_field(line, "ExitCode")),
                    restarts=int(restarts) if restarts and restarts.isdigit() else 0,
                    reason=_field(line, "Reason"),
                )
            )
        return components

    def _sacct(self, scheduler_id: str) -> list[_Component]:
        done = self._run(
            "sacct", "-n", "-P", "-X", "-j", scheduler_id, "-o", "JobID,State,ExitCode"
        )
        if done.returncode != 0:
            if "accounting storage is disabled" in _said(done):
                return []  # no accounting (as in the test cluster): nothing to fall back on
            raise SchedulerError(f"sacct failed: {_said(done)}")
        components = []
        for line in done.stdout.splitlines():
            fields = line.split("|")
            if len(fields) < 3 or not fields[1]:
                continue
            job_id, state, exit_code = fields[:3]
            # A heterogeneous job's components are `leader+offset`; sacct says "CANCELLED by 0".
            _, plus, offset = job_id.partition("+")
            components.append(
                _Component(
                    offset=int(offset) if plus and offset.isdigit() else 0,
                    state=state.split()[0],
                    exit_code=_exit_code(exit_code),
                )
            )
        return components

    def _run(self, command: str, *args: str) -> subprocess.CompletedProcess[str]:
        timeout = self.config.command_timeout_s
        try:
            return subprocess.run(
                [self._bin(command), *args],
                capture_output=True,
                text=True,
                timeout=timeout,
                stdin=subprocess.DEVNULL,
            )
        except subprocess.TimeoutExpired as err:
            raise SchedulerError(f"{command} did not answer within {timeout:g} s") from err
        except OSError as err:
            raise SchedulerError(f"cannot run {command}: {err}") from err


_START_BANNER = (
    'echo "[oni] Slurm job $SLURM_JOB_ID on $(hostname), restart ${SLURM_RESTART_COUNT:-0}, '
    '$(date -Is)"'
)


def _sbatch_lines(options: list[str]) -> list[str]:
    # sbatch reads #SBATCH lines with shell-like quoting, so quoted paths may hold spaces; a
    # newline, though, would end the line early and turn the rest into script.
    for option in options:
        if "\n" in option or "\r" in option:
            raise SchedulerError(f"newline in an sbatch option: {option!r}")
    return [f"#SBATCH {shlex.quote(option)}" for option in options]


def _said(done: subprocess.CompletedProcess[str]) -> str:
    return (done.stderr.strip() or done.stdout.strip() or f"exit status {done.returncode}")[:2000]


def _field(line: str, key: str) -> str | None:
    match = re.search(rf"(?:^|\s){key}=(\S*)", line)
    return match.group(1) if match else None


def _exit_code(value: str | None) -> int | None:
    """Slurm's ``N:S`` (exit status : signal) as a shell would report it: N, or 128+S."""
    match = re.fullmatch(r"(\d+):(\d+)", value or "")
    if match is None:
        return None
    status, signal = int(match.group(1)), int(match.group(2))
    return 128 + signal if signal else status


def _combine(components: list[_Component]) -> JobState:
    """The leader's state, except that any failed component fails the job."""
    for c in components:
        if c.state not in _STATUS:
            raise SchedulerError(f"unexpected Slurm job state {c.state!r}")
    leader = min(components, key=lambda c: c.offset)
    failed = [c for c in components if _STATUS[c.state] == "failed"]
    chosen = leader if _STATUS[leader.state] == "failed" or not failed else failed[0]
    status = _STATUS[chosen.state]
    restarts = max(c.restarts for c in components)
    detail = chosen.reason if chosen.reason not in (None, "", "None") else None
    if status not in _FINAL:
        return JobState(status, reason=detail, restarts=restarts)
    exit_code = chosen.exit_code
    reason = None
    if status != "succeeded":
        which = f"component {chosen.offset} " if len(components) > 1 else ""
        reason = f"Slurm job {which}{chosen.state}" + (f" ({detail})" if detail else "")
        if exit_code is not None:
            reason += f", exit code {exit_code}"
    return JobState(status, exit_code=exit_code, reason=reason, restarts=restarts)
