"""Settings from the environment (prefix ``ONI_``), in one place."""

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from backend.logs import LogFormat
from trainer.annotator import EMBEDDED_LLM_MODEL, EMBEDDED_LLM_PORT

REPO_ROOT = Path(__file__).resolve().parent.parent


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="ONI_", extra="ignore")

    data_dir: Path = Field(default=Path("var"), description="Where SQLite, logs and runs live.")
    database_url: str | None = Field(
        default=None,
        description="SQLAlchemy URL; defaults to SQLite at <data_dir>/oni.db. "
        "PostgreSQL: postgresql+psycopg://user@host:5432/dbname",
    )
    host: str = "127.0.0.1"
    port: int = 8000
    frontend_dist: Path = REPO_ROOT / "frontend" / "dist"
    log_level: Literal["critical", "error", "warning", "info", "debug"] = Field(
        default="info", description="ONI Lab's own loggers (oni.*) and uvicorn's."
    )
    log_format: LogFormat = Field(
        default="text", description="text: readable lines; json: one JSON object a line."
    )

    @field_validator("log_level", mode="before")
    @classmethod
    def _lower(cls, level: object) -> object:
        return level.lower() if isinstance(level, str) else level

    llm_url: str | None = Field(
        default=None,
        description="OpenAI-compatible base URL ending in /v1 (e.g. a vLLM server). Unset: "
        "`oni serve` starts the embedded llama.cpp server on llm_port and uses it.",
    )
    llm_port: int = Field(default=EMBEDDED_LLM_PORT, description="Port of the embedded LLM server.")
    llm_model: str = Field(
        default=EMBEDDED_LLM_MODEL, description="Model name sent to the LLM server."
    )
    llm_api_key: SecretStr | None = Field(
        default=None,
        description="API key of the LLM server at llm_url (vLLM --api-key, a hosted endpoint): "
        "sent by the backend's checks and given to runs on that server in a file of their run "
        "directory (mode 0600), never on a command line, in a log or in SQL. Runs naming another "
        "llm_url get no key: the key is not handed to servers the backend was not told of.",
    )
    llm_probe_timeout_s: float = Field(
        default=5.0, gt=0, le=60,
        description="How long a launch (and /api/health) waits for the LLM server's /models; "
        "no answer in time is 'busy', not 'down'.",
    )  # fmt: skip

    public_url: str | None = Field(
        default=None,
        description="The backend's URL as trainers reach it (default http://<host>:<port>); "
        "on Slurm, a name the compute nodes resolve.",
    )
    max_local_runs: int = Field(
        default=1, ge=1, description="Local runs training at once; the rest wait queued."
    )
    cancel_grace_s: float = Field(
        default=10.0, gt=0, description="Seconds between SIGTERM and SIGKILL on cancel."
    )
    supervisor_interval_s: float = Field(
        default=1.0, gt=0, description="How often run states are checked and queued runs started."
    )
    supervise: bool = Field(
        default=True, description="Start queued runs and watch running ones (off: API only)."
    )

    demo_run: bool = Field(
        default=False,
        description="On a database without runs, queue a short demo run at start (`oni serve` "
        "turns this on unless --no-demo).",
    )
    slurm_enabled: bool = Field(default=False, description="Offer the Slurm scheduler.")
    slurm_llm_model_path: str | None = Field(
        default=None,
        description="Model path (on the cluster) that a Slurm run without llm_url serves with "
        "vLLM in its own heterogeneous-job component. Unset: Slurm runs use llm_url.",
    )
    slurm_llm_port: int = Field(default=8000, description="Port of that vLLM server.")
    vllm_bin: str = Field(
        default="vllm",
        description="The vllm executable that LLM component runs, as the GPU nodes see it: "
        "vLLM has a venv of its own (`make vllm`: <checkout>/.venv-vllm/bin/vllm on the shared "
        "filesystem). Default: vllm on their PATH.",
    )
    slurm_llm_gpus: int = Field(default=1, ge=0, description="GPUs of the LLM component.")
    slurm_llm_cpus: int = Field(default=4, ge=1, description="CPUs of the LLM component.")
    slurm_partition: str | None = Field(default=None, description="Default: the cluster's.")
    slurm_time_limit: str = Field(default="24:00:00", description="sbatch --time per component.")
    slurm_trainer_cpus: int = Field(default=8, ge=1, description="CPUs of the trainer component.")
    slurm_trainer_gpus: int = Field(default=0, ge=0, description="GPUs of the trainer component.")
    slurm_extra_args: list[str] = Field(
        default=[], description='More #SBATCH options, as JSON: ["--account=rl", "--mem=64G"].'
    )
    slurm_bin_dir: Path | None = Field(default=None, description="Where sbatch is, if not on PATH.")
    slurm_command_timeout_s: float = Field(default=30.0, gt=0)

    @property
    def runs_dir(self) -> Path:
        return self.data_dir / "runs"

    @property
    def resolved_public_url(self) -> str:
        return self.public_url or f"http://{self.host}:{self.port}"

    @property
    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'oni.db').resolve()}"


@lru_cache
def get_settings() -> Settings:
    return Settings()


def llm_key(settings: Settings) -> str | None:
    """The backend's LLM API key in clear, for the one place it is sent."""
    return settings.llm_api_key.get_secret_value() if settings.llm_api_key else None
