"""Settings from the environment (prefix ``ONI_``), in one place."""

from functools import lru_cache
from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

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
    log_level: str = "info"
    llm_url: str | None = Field(
        default=None,
        description="OpenAI-compatible base URL ending in /v1 (e.g. a vLLM server). Unset: "
        "`oni serve` starts the embedded llama.cpp server on llm_port and uses it.",
    )
    llm_port: int = Field(default=EMBEDDED_LLM_PORT, description="Port of the embedded LLM server.")
    llm_model: str = Field(
        default=EMBEDDED_LLM_MODEL, description="Model name sent to the LLM server."
    )

    @property
    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'oni.db').resolve()}"


@lru_cache
def get_settings() -> Settings:
    return Settings()
