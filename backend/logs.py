"""One log configuration for ``oni serve``: ONI's own loggers (``oni.*``) and uvicorn's, at
``ONI_LOG_LEVEL``, as readable lines or, with ``ONI_LOG_FORMAT=json``, one JSON object a line
(for a log shipper). Handed to uvicorn as its ``log_config``, so nothing configures twice."""

import json
import logging
from typing import Any, Literal

LogFormat = Literal["text", "json"]
TEXT_FORMAT = "%(asctime)s %(levelname)-7s %(name)s: %(message)s"


class JsonLines(logging.Formatter):
    """``{"time", "level", "logger", "message"}`` (and ``"exception"``) per record."""

    def format(self, record: logging.LogRecord) -> str:
        entry: dict[str, Any] = {
            "time": self.formatTime(record, "%Y-%m-%dT%H:%M:%S%z"),
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        if record.exc_info:
            entry["exception"] = self.formatException(record.exc_info)
        return json.dumps(entry, ensure_ascii=False)


def log_config(level: str, fmt: LogFormat) -> dict[str, Any]:
    """A ``logging.config.dictConfig`` for ``oni``, ``uvicorn`` and ``uvicorn.access``."""
    formatter: dict[str, Any] = (
        {"()": f"{__name__}.JsonLines"} if fmt == "json" else {"format": TEXT_FORMAT}
    )
    logger = {"handlers": ["stderr"], "level": level.upper(), "propagate": False}
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "formatters": {"oni": formatter},
        "handlers": {
            "stderr": {
                "class": "logging.StreamHandler",
                "formatter": "oni",
                "stream": "ext://sys.stderr",
            },
        },  # fmt: skip
        "loggers": {name: dict(logger) for name in ("oni", "uvicorn", "uvicorn.access")},
    }
