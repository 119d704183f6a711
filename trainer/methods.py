"""Reward methods and label sources by name: the one place a ``--method`` is turned into code."""

from collections.abc import Callable
from typing import Any

from trainer.annotator.options import annotator_config, sink_path
from trainer.labels import LabelSource, ScriptedLabelSource
from trainer.rewards.base import IntrinsicReward
from trainer.rewards.none import NoIntrinsicReward
from trainer.rewards.retrieval import RetrievalReward

METHODS: dict[str, Callable[[], IntrinsicReward]] = {
    "none": NoIntrinsicReward,
    "retrieval": RetrievalReward,
}


def _llm_source(cfg: Any) -> LabelSource:
    # Imported here: the annotator process machinery is only needed by runs that use it.
    from trainer.annotator.process import AnnotatorLabelSource

    return AnnotatorLabelSource(annotator_config(cfg), sink_path(cfg))


LABEL_SOURCES: dict[str, Callable[[Any], LabelSource]] = {
    "llm": _llm_source,
    "scripted": lambda cfg: ScriptedLabelSource(),
}


def make_method(cfg: Any) -> IntrinsicReward:
    return METHODS[cfg.oni_method]()


def make_label_source(cfg: Any, method: IntrinsicReward) -> LabelSource | None:
    if isinstance(method, NoIntrinsicReward) or cfg.oni_label_source == "none":
        return None
    return LABEL_SOURCES[cfg.oni_label_source](cfg)
