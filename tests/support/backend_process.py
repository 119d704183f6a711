"""`oni serve` as a real process for end-to-end tests: started on a port, waited for, stopped."""

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx

from backend.services.llm_check import QUICK_PROBE_S

ONI = [sys.executable, "-m", "backend.cli"]
START_TIMEOUT_S = 60
# /api/health asks the LLM server too, for up to QUICK_PROBE_S: a busy one (a trainer's annotator
# keeps it so after a restart) answers no sooner, so a client that gives up at the same bound
# never hears the backend that is up.
HEALTH_TIMEOUT_S = QUICK_PROBE_S + 5


class BackendProcess:
    def __init__(self, data_dir: Path, port: int, *args: str, **env: str) -> None:
        self.data_dir = data_dir
        self.port = port
        self.url = f"http://127.0.0.1:{port}"
        self.args = ["serve", "--port", str(port), *args]
        self.env = {**os.environ, "ONI_DATA_DIR": str(data_dir), **env}
        self.log_path = data_dir / "serve.log"
        self.process: subprocess.Popen[bytes] | None = None

    def oni(self, *args: str) -> str:
        """Another `oni` command against the same data (e.g. `token create`); its stdout."""
        return subprocess.run(
            [*ONI, *args], env=self.env, capture_output=True, text=True, timeout=60, check=True
        ).stdout.strip()

    def token(self, role: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.oni('token', 'create', '--role', role)}"}

    def start(self) -> "BackendProcess":
        with self.log_path.open("a") as log:
            self.process = subprocess.Popen(
                [*ONI, *self.args], env=self.env, stdout=log, stderr=subprocess.STDOUT
            )
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            try:
                httpx.get(f"{self.url}/api/health", timeout=HEALTH_TIMEOUT_S).raise_for_status()
                return self
            except httpx.TransportError:
                if self.process.poll() is not None:
                    raise RuntimeError(f"oni serve exited:\n{self.log()}") from None
                if time.monotonic() > deadline:
                    raise TimeoutError(
                        f"oni serve not up in {START_TIMEOUT_S} s:\n{self.log()}"
                    ) from None
                time.sleep(0.3)

    def stop(self) -> int:
        assert self.process is not None
        self.process.send_signal(signal.SIGTERM)
        try:
            return self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait(timeout=10)

    def log(self) -> str:
        return self.log_path.read_text() if self.log_path.exists() else ""

    def __enter__(self) -> "BackendProcess":
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        if self.process is not None and self.process.poll() is None:
            self.stop()
        # A trainer outlives its backend by design (the next one adopts it); a test's must not,
        # also when the test failed before its runs ended.
        for job_pid in (self.data_dir / "runs").glob("*/job.pid"):
            kill_group(job_pid.parent)


def kill_group(job_dir: Path) -> None:
    """SIGKILL whatever is left of a run's process group (a killed trainer's workers)."""
    group = int((job_dir / "job.pid").read_text().split(":")[0])
    with contextlib.suppress(ProcessLookupError):
        os.killpg(group, signal.SIGKILL)
