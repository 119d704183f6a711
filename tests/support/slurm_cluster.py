"""A real Slurm cluster on this machine for the tests: munged, slurmctld and two slurmd.

Everything lives in a temporary directory (key, sockets, state, logs) and runs as root, the way
CI runs ``make test``; nothing under /etc is read or changed. Two nodes share this machine,
each with half its CPUs: Slurm's backfill scheduler (the only one that starts heterogeneous jobs)
must be able to place each component on a different node, so a one-node cluster never starts a
two-component job (docs/slurm.md, "The test cluster"). The nodes' NodeAddr is 127.0.0.1.
"""

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.support.ports import free_port

NODES = ("node1", "node2")
START_TIMEOUT_S = 60
COMMAND_TIMEOUT_S = 20
STOP_TIMEOUT_S = 10
# AuthInfo's cred_expire: how long a step credential lives, and so how long Slurm holds a
# requeued job before it may start again (its default 120 s would make the requeue test wait
# two minutes). Long enough for a step to launch on a loaded machine.
REQUEUE_HOLD_S = 15
# squeue lists recently finished jobs too; teardown waits for these only.
LIVE_STATES = "PENDING,CONFIGURING,REQUEUED,RUNNING,COMPLETING,SUSPENDED,STOPPED,SIGNALING"
CLIENTS = ("sbatch", "squeue", "scontrol", "scancel", "sinfo", "srun")
DAEMONS = ("slurmctld", "slurmd", "munged")
# Debian puts the daemons in /usr/sbin, which a non-login PATH may lack.
SEARCH_PATH = os.pathsep.join([os.environ.get("PATH", ""), "/usr/sbin", "/sbin"])


@dataclass(frozen=True)
class SlurmCluster:
    root: Path
    conf: Path
    nodes: tuple[str, ...]
    cpus_per_node: int

    def run(self, *args: str) -> subprocess.CompletedProcess[str]:
        """A Slurm client command against this cluster (checked, under a timeout)."""
        return subprocess.run(
            args, env={**os.environ, "SLURM_CONF": str(self.conf)}, capture_output=True,
            text=True, timeout=COMMAND_TIMEOUT_S, check=True,
        )  # fmt: skip


def _binaries() -> dict[str, str]:
    found = {name: shutil.which(name, path=SEARCH_PATH) for name in CLIENTS + DAEMONS}
    missing = sorted(name for name, path in found.items() if path is None)
    if missing:
        pytest.fail(
            f"Slurm/munge binaries missing ({', '.join(missing)}): run `make test`, which "
            "installs Debian's slurm-wlm and munge (apt-get, as root)"
        )
    return {name: path for name, path in found.items() if path is not None}


def _slurm_conf(root: Path, cpus: int, memory_mb: int) -> str:
    host = socket.gethostname().split(".")[0]
    nodes = "\n".join(
        f"NodeName={node} NodeHostname={host} NodeAddr=127.0.0.1 Port={free_port()} "
        f"CPUs={cpus} RealMemory={memory_mb} State=UNKNOWN"
        for node in NODES
    )
    return f"""\
ClusterName=onitest
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={free_port()}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={root}/run/munge.sock,cred_expire={REQUEUE_HOLD_S}
StateSaveLocation={root}/state
SlurmdSpoolDir={root}/spool/%n
SlurmctldPidFile={root}/run/slurmctld.pid
SlurmdPidFile={root}/run/slurmd-%n.pid
SlurmctldLogFile={root}/log/slurmctld.log
SlurmdLogFile={root}/log/slurmd-%n.log
PlugStackConfig={root}/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
SchedulerType=sched/backfill
# Heterogeneous jobs start only from the backfill scheduler: run it every second, not every 30 s.
SchedulerParameters=bf_interval=1
ReturnToService=2
MinJobAge=60
KillWait=2
{nodes}
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
"""


def _start(argv: list[str], what: str, logs: Path) -> None:
    """Start a daemon (they fork into the background and exit 0 once they are up)."""
    done = subprocess.run(argv, capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S)
    if done.returncode != 0:
        pytest.fail(f"{what} did not start: {done.stderr.strip()}\n{_log_tails(logs)}")


def _log_tails(logs: Path) -> str:
    return "\n".join(
        f"--- {log.name}\n" + "\n".join(log.read_text(errors="replace").splitlines()[-15:])
        for log in sorted(logs.glob("*.log"))
    )


def _wait_idle(sinfo: str, nodes: tuple[str, ...], logs: Path) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    states: dict[str, str] = {}
    while time.monotonic() < deadline:
        done = subprocess.run(
            [sinfo, "-h", "-N", "-o", "%N %t"], capture_output=True, text=True,
            timeout=COMMAND_TIMEOUT_S,
        )  # fmt: skip
        states = dict(line.split() for line in done.stdout.splitlines() if line.strip())
        if set(states) == set(nodes) and all(s == "idle" for s in states.values()):
            return
        time.sleep(0.5)
    pytest.fail(f"Slurm nodes not idle after {START_TIMEOUT_S} s: {states}\n{_log_tails(logs)}")


def _cancel_all(bins: dict[str, str]) -> None:
    """Cancel every job and give Slurm the time to end their processes (KillWait=2)."""
    subprocess.run([bins["scancel"], "--user=root"], capture_output=True, timeout=COMMAND_TIMEOUT_S)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    while time.monotonic() < deadline:
        done = subprocess.run(
            [bins["squeue"], "-h", "-t", LIVE_STATES, "-o", "%A"], capture_output=True, text=True,
            timeout=COMMAND_TIMEOUT_S,
        )  # fmt: skip
        if done.returncode != 0 or not done.stdout.strip():
            return
        time.sleep(0.2)


def _stop(pid_files: list[Path]) -> None:
    """End the daemons we started, by the pids they wrote: all at once (each takes ~2 s)."""
    pids = []
    for pid_file in pid_files:
        try:
            pids.append(int(pid_file.read_text().strip()))
        except (OSError, ValueError):
            continue
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        while pids and time.monotonic() < deadline:
            pids = [pid for pid in pids if Path(f"/proc/{pid}").exists()]
            time.sleep(0.1)
        if not pids:
            return


def _memory_mb() -> int:
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2**20


@pytest.fixture(scope="session")
def slurm_cluster() -> Iterator[SlurmCluster]:
    """A running cluster; ``SLURM_CONF`` points at it for the session (schedulers inherit it)."""
    if os.geteuid() != 0:
        pytest.fail("the Slurm test cluster runs its daemons as root (as `make test` does in CI)")
    bins = _binaries()
    root = Path(tempfile.mkdtemp(prefix="oni-slurm-"))
    # munged wants every directory above its socket searchable by all, and its key private.
    root.chmod(0o755)
    for sub in ("run", "state", "log", *(f"spool/{node}" for node in NODES)):
        (root / sub).mkdir(parents=True)
    (root / "run").chmod(0o755)
    private = root / "munge"
    private.mkdir(mode=0o700)
    key = private / "munge.key"
    key.write_bytes(os.urandom(1024))
    key.chmod(0o400)
    (root / "plugstack.conf").write_text("")  # not Debian's /etc/slurm/plugstack.conf
    cpus = max(1, (os.cpu_count() or 1) // len(NODES))
    conf = root / "slurm.conf"
    conf.write_text(_slurm_conf(root, cpus, max(1, _memory_mb() // len(NODES))))
    cluster = SlurmCluster(root=root, conf=conf, nodes=NODES, cpus_per_node=cpus)
    logs = root / "log"
    previous_conf = os.environ.get("SLURM_CONF")
    os.environ["SLURM_CONF"] = str(conf)
    try:
        _start(
            [bins["munged"], f"--socket={root}/run/munge.sock", f"--key-file={key}",
             f"--pid-file={root}/run/munged.pid", f"--log-file={logs}/munged.log",
             f"--seed-file={private}/munged.seed"],
            "munged", logs,
        )  # fmt: skip
        _start([bins["slurmctld"], "-f", str(conf)], "slurmctld", logs)
        for node in NODES:
            _start([bins["slurmd"], "-f", str(conf), "-N", node], f"slurmd {node}", logs)
        _wait_idle(bins["sinfo"], NODES, logs)
        yield cluster
    finally:
        _cancel_all(bins)
        run = root / "run"
        _stop([run / "slurmctld.pid", *(run / f"slurmd-{node}.pid" for node in NODES)])
        _stop([run / "munged.pid"])
        if previous_conf is None:
            os.environ.pop("SLURM_CONF", None)
        else:
            os.environ["SLURM_CONF"] = previous_conf
        shutil.rmtree(root, ignore_errors=True)
