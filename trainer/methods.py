"""Reward methods and label sources by name: the one place a ``--method`` is turned into code."""

from collections.abc import Callable
from typing import Any

from trainer.labels import LabelSource, ScriptedLabelSource
from trainer.rewards.base import IntrinsicReward
from trainer.rewards.none import NoIntrinsicReward
from trainer.rewards.retrieval import RetrievalReward

METHODS: dict[str, Callable[[], IntrinsicReward]] = {
    "none": NoIntrinsicReward,
    "retrieval": RetrievalReward,
}
LABEL_SOURCES: dict[str, Callable[[], LabelSource]] = {
    "scripted": ScriptedLabelSource,
}


def make_method(cfg: Any) -> IntrinsicReward:
    return METHODS[cfg.oni_method]()


def make_label_source(cfg: Any, method: IntrinsicReward) -> LabelSource | None:
    if isinstance(method, NoIntrinsicReward) or cfg.oni_label_source == "none":
        return None
    return LABEL_SOURCES[cfg.oni_label_source]()
