"""The Slurm scheduler against a real cluster (tests/support/slurm_cluster.py): munged, slurmctld
and two slurmd on this machine, real sbatch/squeue/scontrol/scancel, real processes."""

import dataclasses
import shlex
import subprocess
import sys
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import pytest

from backend.scheduler.base import JobSpec, JobState, LLMServerSpec, SchedulerError
from backend.scheduler.slurm import SlurmConfig, SlurmScheduler
from oni_core.run_layout import SLURM_SCRIPT_FILE
from tests.support.ports import free_port
from tests.support.slurm_cluster import REQUEUE_HOLD_S, SlurmCluster

pytestmark = pytest.mark.slurm

WAIT_S = 30
POLL_S = 0.1
# One CPU per component: the test cluster's nodes have half of a 2-core machine each.
CONFIG = SlurmConfig(time_limit="00:05:00", trainer_cpus=1, llm_cpus=1, command_timeout_s=20)

# The trainer stand-in of the heterogeneous job: fetch what `--llm-url` serves and keep it.
FETCH = """
import sys, time, urllib.request
url = sys.argv[sys.argv.index("--llm-url") + 1]
open("url.txt", "w").write(url)
deadline = time.monotonic() + 20
while True:  # the server component starts beside us, not before us
    try:
        body = urllib.request.urlopen(url, timeout=2).read().decode()
        break
    except OSError:
        if time.monotonic() > deadline:
            raise
        time.sleep(0.2)
open("got.txt", "w").write(body)
"""


@pytest.fixture
def scheduler(slurm_cluster: SlurmCluster) -> SlurmScheduler:
    return SlurmScheduler(CONFIG)


def _job(run_dir: Path, command: list[str], **fields: object) -> JobSpec:
    run_dir.mkdir(parents=True, exist_ok=True)
    run_id = int(uuid.uuid4().int % 1_000_000_000)  # a fresh job name per test
    return JobSpec(run_id, run_dir, command, run_dir / "train.log", **fields)  # type: ignore[arg-type]


def _wait(
    scheduler: SlurmScheduler, job_id: str, run_dir: Path, done: Callable[[JobState], bool]
) -> tuple[JobState, list[str]]:
    """Poll until ``done``; returns the last state and the statuses seen, in order."""
    seen: list[str] = []
    deadline = time.monotonic() + WAIT_S
    while True:
        state = scheduler.state(job_id, run_dir)
        if not seen or seen[-1] != state.status:
            seen.append(state.status)
        if done(state):
            return state, seen
        assert time.monotonic() < deadline, f"job {job_id} still {state} after {WAIT_S} s: {seen}"
        time.sleep(POLL_S)


def _final(state: JobState) -> bool:
    return state.status in ("succeeded", "failed", "cancelled", "unknown")


def _wait_for_file(path: Path) -> str:
    deadline = time.monotonic() + WAIT_S
    while not (path.exists() and path.read_text().strip()):
        assert time.monotonic() < deadline, f"{path} not written"
        time.sleep(POLL_S)
    return path.read_text()


def _gone(pid: int) -> bool:
    deadline = time.monotonic() + WAIT_S
    while Path(f"/proc/{pid}").exists():
        if time.monotonic() > deadline:
            return False
        time.sleep(POLL_S)
    return True


def test_a_job_runs_to_success_in_its_run_dir(scheduler: SlurmScheduler, tmp_path: Path) -> None:
    run_dir = tmp_path / "runs" / "a run's dir"  # a space and a quote in every path
    # A multi-line argument too (quoted in the script's body, where newlines are safe).
    command = ["sh", "-c", 'sleep 1\necho made > out.txt\nprintf %s "$ONI_TEST_VALUE" > env.txt\n'
               "echo trainer says hi"]  # fmt: skip
    job = _job(run_dir, command, env={"ONI_TEST_VALUE": "it's $HOME; `x`"})
    job_id = scheduler.submit(job)

    state, seen = _wait(scheduler, job_id, run_dir, _final)
    assert state.status == "succeeded", state
    assert state.exit_code == 0
    assert "running" in seen and seen[-1] == "succeeded"
    assert set(seen) <= {"pending", "running", "succeeded"}
    assert (run_dir / "out.txt").read_text() == "made\n"
    assert (run_dir / "env.txt").read_text() == "it's $HOME; `x`"  # exported verbatim
    log = job.log_path.read_text()
    assert "trainer says hi" in log and f"Slurm job {job_id} on" in log
    assert (run_dir / SLURM_SCRIPT_FILE).read_text() == scheduler.script(job)


def test_a_failing_command_fails_with_its_exit_code(
    scheduler: SlurmScheduler, tmp_path: Path
) -> None:
    job = _job(tmp_path / "run", ["sh", "-c", "echo about to fail; exit 3"])
    job_id = scheduler.submit(job)

    state, _ = _wait(scheduler, job_id, job.run_dir, _final)
    assert state.status == "failed"
    assert state.exit_code == 3
    assert state.reason is not None and "FAILED" in state.reason


def test_cancel_stops_a_running_job_and_its_processes(
    scheduler: SlurmScheduler, tmp_path: Path
) -> None:
    job = _job(tmp_path / "run", ["sh", "-c", "echo $$ > task.pid; exec sleep 300"])
    job_id = scheduler.submit(job)
    _wait(scheduler, job_id, job.run_dir, lambda s: s.status == "running")
    pid = int(_wait_for_file(job.run_dir / "task.pid"))
    assert Path(f"/proc/{pid}").exists()

    scheduler.cancel(job_id)
    state, _ = _wait(scheduler, job_id, job.run_dir, _final)
    assert state.status == "cancelled"
    assert _gone(pid), f"task {pid} outlived its cancelled job"
    scheduler.cancel(job_id)  # idempotent: cancelling a finished job does nothing


def test_find_knows_a_live_job_by_run_id(scheduler: SlurmScheduler, tmp_path: Path) -> None:
    job = _job(tmp_path / "run", ["sleep", "300"])
    job_id = scheduler.submit(job)
    try:
        assert scheduler.find(job.run_id, job.run_dir) == job_id
        assert scheduler.find(job.run_id + 1, job.run_dir) is None
    finally:
        scheduler.cancel(job_id)
    _wait(scheduler, job_id, job.run_dir, _final)
    assert scheduler.find(job.run_id, job.run_dir) is None  # no longer live


def test_heterogeneous_job_trainer_reaches_its_llm_component(
    scheduler: SlurmScheduler, tmp_path: Path
) -> None:
    run_dir = tmp_path / "het run"
    run_dir.mkdir()
    nonce = uuid.uuid4().hex
    (run_dir / "v1").write_text(nonce)  # what the "LLM server" answers at /v1
    port = free_port()
    server = LLMServerSpec(
        command=[sys.executable, "-m", "http.server", str(port), "--bind", "0.0.0.0"],
        port=port,
        gpus=0,  # the test cluster has no GPUs
    )
    job = _job(run_dir, [sys.executable, "-c", FETCH], llm_server=server)
    job_id = scheduler.submit(job)
    assert scheduler.find(job.run_id, run_dir) == job_id  # the leader's id, not a component's

    state, seen = _wait(scheduler, job_id, run_dir, _final)
    assert state.status == "succeeded", (state, job.log_path.read_text())
    assert (run_dir / "url.txt").read_text() == f"http://127.0.0.1:{port}/v1"
    # The trainer component read what only the LLM component serves: both ran, and the
    # generated URL led from one to the other. (The server's own access-log line is not checked:
    # srun may drop the last output of a step it kills when the job ends.)
    assert (run_dir / "got.txt").read_text() == nonce


def test_a_requeued_job_runs_again_in_the_same_run_dir(
    scheduler: SlurmScheduler,
    slurm_cluster: SlurmCluster,
    tmp_path: Path,
) -> None:
    job = _job(tmp_path / "run", ["sh", "-c", "echo $$ >> starts; exec sleep 300"])
    job_id = scheduler.submit(job)
    starts = job.run_dir / "starts"
    _wait(scheduler, job_id, job.run_dir, lambda s: s.status == "running")
    first = int(_wait_for_file(starts).split()[0])

    slurm_cluster.run("scontrol", "requeue", job_id)  # what preemption with requeue does
    state, _ = _wait(scheduler, job_id, job.run_dir, lambda s: s.status == "pending")
    assert state.restarts == 1
    assert _gone(first), "the requeued job's first attempt did not end"
    # Slurm holds a requeued job until the first attempt's revoked credential has expired (the
    # test cluster's cred_expire, REQUEUE_HOLD_S). Starting it before then (`scontrol update
    # StartTime=now` at once) made the second launch fail now and then: "Job credential
    # revoked", the job FAILED with exit code 1. After the hold, StartTime=now only saves
    # waiting for the controller's next periodic scheduling pass.
    time.sleep(REQUEUE_HOLD_S + 1)
    slurm_cluster.run("scontrol", "update", f"JobId={job_id}", "StartTime=now")
    state, _ = _wait(scheduler, job_id, job.run_dir, lambda s: s.status == "running")
    assert state.restarts == 1
    deadline = time.monotonic() + WAIT_S
    while len(starts.read_text().split()) < 2:
        assert time.monotonic() < deadline, "the requeued job did not run its command again"
        time.sleep(POLL_S)
    scheduler.cancel(job_id)
    assert "restart 1" in job.log_path.read_text()  # appended to, not truncated
    assert "restart 0" in job.log_path.read_text()


def test_unknown_ids(scheduler: SlurmScheduler, tmp_path: Path) -> None:
    assert scheduler.state("987654321", tmp_path).status == "unknown"
    assert scheduler.state("not-an-id", tmp_path).status == "unknown"
    scheduler.cancel("987654321")  # nothing to cancel is not an error


def test_sbatch_refusal_is_a_scheduler_error(slurm_cluster: SlurmCluster, tmp_path: Path) -> None:
    refused = SlurmScheduler(SlurmConfig(partition="no-such-partition", trainer_cpus=1))
    with pytest.raises(SchedulerError, match="(?i)partition"):
        refused.submit(_job(tmp_path / "run", ["true"]))


# -- the script alone (no cluster) ----------------------------------------------------------


def _sbatch_options(script: str) -> list[list[str]]:
    """Each component's #SBATCH options, read back the way sbatch reads them (shell quoting)."""
    components: list[list[str]] = [[]]
    for line in script.splitlines():
        if line == "#SBATCH hetjob":
            components.append([])
        elif line.startswith("#SBATCH "):
            words = shlex.split(line.removeprefix("#SBATCH "))
            assert len(words) == 1, line
            components[-1].append(words[0])
    return components


def test_script_is_stable_and_quotes_paths() -> None:
    run_dir = Path("/srv/oni runs/it's run 7")
    command = ["/opt/my venv/bin/python", "-m", "backend.cli", "train", "--llm-goal", "a b'c"]
    server = LLMServerSpec(["vllm", "serve", "/models/Llama 3", "--port", "8000"], 8000, gpus=2)
    job = JobSpec(7, run_dir, command, run_dir / "train 100%.log", {"A_B": "x y"}, server)
    config = SlurmConfig(partition="gpu", trainer_gpus=0, extra_args=("--account=rl",))
    script = SlurmScheduler(config).script(job)

    assert script == SlurmScheduler(config).script(job)
    llm, trainer = _sbatch_options(script)
    assert {
        "--job-name=oni-run-7", f"--chdir={run_dir}", "--requeue", "--open-mode=append",
        f"--output={run_dir}/train 100%%.log",  # `%%` is sbatch's literal percent sign
        "--partition=gpu", "--gres=gpu:2", "--account=rl", "--cpus-per-task=4",
    } <= set(llm)  # fmt: skip
    assert "--gres=gpu:2" not in trainer and {"--partition=gpu", "--account=rl"} <= set(trainer)
    assert "export A_B='x y'" in script
    srun_lines = [shlex.split(line) for line in script.splitlines() if line.startswith("srun ")]
    assert srun_lines[0][-6:-1] == server.command and srun_lines[0][-1] == "&"
    assert srun_lines[1][-len(command) - 2 :] == [*command, "--llm-url", "$llm_url"]
    checked = subprocess.run(["bash", "-n"], input=script, text=True, capture_output=True)
    assert checked.returncode == 0, checked.stderr

    single = SlurmScheduler(config).script(JobSpec(8, run_dir, command, run_dir / "log"))
    assert "hetjob" not in single and "--llm-url" not in single
    assert shlex.split(single.splitlines()[-1])[-len(command) :] == command


@pytest.mark.parametrize(
    "fields",
    [{"env": {"BAD-NAME": "x"}}, {"run_dir": Path("/r/two\nlines")}, {"log_path": Path("/a\rb")}],
)
def test_script_refuses_what_would_break_it(fields: dict[str, object]) -> None:
    job = JobSpec(1, Path("/r"), ["true"], Path("/r/log"))
    with pytest.raises(SchedulerError):
        SlurmScheduler(SlurmConfig()).script(dataclasses.replace(job, **fields))  # type: ignore[arg-type]


def test_no_cluster_binaries_is_a_scheduler_error(tmp_path: Path) -> None:
    missing = SlurmScheduler(SlurmConfig(bin_dir=tmp_path))
    with pytest.raises(SchedulerError, match="cannot run squeue"):
        missing.state("1", tmp_path)
