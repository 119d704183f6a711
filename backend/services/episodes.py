"""A run's recorded episodes (trainer/traces/), read from its run directory for the viewer."""

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from backend.services.errors import FieldError
from oni_core.run_layout import TRACES_DIR, TRAINER_OUT
from trainer.traces.store import check_id, list_episodes, read_episode, read_frames

MAX_FRAMES = 200  # per request: ~1.2 MB of JSON


def _directory(run_dir: str | None) -> Path | None:
    return None if run_dir is None else Path(run_dir) / TRAINER_OUT / TRACES_DIR


def _summary(meta: dict[str, Any]) -> dict[str, Any]:
    meta["recorded"] = datetime.fromtimestamp(meta.pop("modified"), UTC)
    return meta


def episodes(run_dir: str | None) -> list[dict[str, Any]]:
    directory = _directory(run_dir)
    return [] if directory is None else [_summary(m) for m in list_episodes(directory)]


def _checked(run_dir: str | None, episode: str) -> Path:
    directory = _directory(run_dir)
    try:
        check_id(episode)
    except ValueError as error:
        raise FieldError("episode", str(error), 422) from error
    if directory is None or not (directory / f"{episode}.json").is_file():
        raise FieldError("episode", f"the run has no recorded episode {episode!r}", 404)
    return directory


def episode_steps(run_dir: str | None, episode: str) -> dict[str, Any]:
    directory = _checked(run_dir, episode)
    try:
        data = read_episode(directory, episode)
    except FileNotFoundError as error:  # pruned by the trainer meanwhile
        raise FieldError("episode", f"episode {episode!r} was just pruned", 404) from error
    from trainer.envs.actions import (
        ACTION_NAMES,  # here: NLE loads when a trace is read, not at start
    )

    data["actions"] = [None if a is None else ACTION_NAMES[a] for a in data["actions"]]
    return _summary(data)


def episode_frames(run_dir: str | None, episode: str, start: int, count: int) -> dict[str, Any]:
    directory = _checked(run_dir, episode)
    try:
        return read_frames(directory, episode, start, min(count, MAX_FRAMES))
    except FileNotFoundError as error:
        raise FieldError("episode", f"episode {episode!r} was just pruned", 404) from error
