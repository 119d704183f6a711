"""GET /api/runs/{id}/episodes and one episode's steps and frames (the run page's viewer)."""

from datetime import datetime
from typing import Literal

from pydantic import Field

from backend.schemas.common import Schema

EpisodeEnd = Literal["death", "success", "truncated"]


class EpisodeSummary(Schema):
    id: str = Field(description="w003-000012: episode 12 of rollout worker 3; eval-...: oni eval.")
    source: Literal["train", "eval"]
    steps: int
    end: EpisodeEnd
    death_cause: str | None = Field(description="The message that came with 'You die...'.")
    return_env: float = Field(description="Sum of the task's reward over the episode.")
    stats: dict[str, float] = Field(description="The episode's stats (kills, gold, scout...).")
    recorded: datetime


class EpisodeList(Schema):
    run_id: int
    episodes: list[EpisodeSummary] = Field(description="Newest first.")


class EpisodeSteps(EpisodeSummary):
    """Per frame i (0 is the reset, which no step produced: its step fields are null): the
    captions shown, and for the step that led to it the action, r_env, N(c), r_int and total."""

    frames: int
    captions: list[list[str]]
    actions: list[str | None] = Field(description="Action names (NLE's), null for frame 0.")
    r_env: list[float | None]
    counts: list[float | None] = Field(description="N(c): times the caption was seen so far.")
    r_int: list[float | None] = Field(description="The method's r_int(c); null where the "
                                      "learner has not written it (yet).")  # fmt: skip
    total: list[float | None] = Field(description="The reward the learner trained on.")


class Frame(Schema):
    rows: list[str] = Field(description="The 24 rows of the terminal, 80 characters each.")
    colors: list[list[int]] = Field(description="NetHack colour (0-15) of each character.")


class EpisodeFrames(Schema):
    start: int
    total: int = Field(description="Frames the episode has.")
    frames: list[Frame]
