"""A run's recorded episodes: the list, one episode's steps, its frames a page at a time. Like
the run's files they need a token (automation or admin)."""

from typing import Annotated

from fastapi import APIRouter, Query

from backend.api.deps import AutomationToken, SessionDep, get_run_or_404
from backend.schemas.common import Id, Offset
from backend.schemas.episodes import EpisodeFrames, EpisodeList, EpisodeSteps, EpisodeSummary
from backend.services.episodes import MAX_FRAMES, episode_frames, episode_steps, episodes

router = APIRouter(prefix="/runs", tags=["runs"])


@router.get("/{run_id}/episodes", response_model=EpisodeList)
def list_run_episodes(run_id: Id, session: SessionDep, _token: AutomationToken) -> EpisodeList:
    run = get_run_or_404(session, run_id)
    found = [EpisodeSummary.model_validate(m) for m in episodes(run.run_dir)]
    return EpisodeList(run_id=run_id, episodes=found)


@router.get("/{run_id}/episodes/{episode}", response_model=EpisodeSteps)
def get_episode(
    run_id: Id, episode: str, session: SessionDep, _token: AutomationToken
) -> EpisodeSteps:
    run = get_run_or_404(session, run_id)
    return EpisodeSteps.model_validate(episode_steps(run.run_dir, episode))


@router.get("/{run_id}/episodes/{episode}/frames", response_model=EpisodeFrames)
def get_episode_frames(
    run_id: Id, episode: str, session: SessionDep, _token: AutomationToken,
    start: Offset = 0, count: Annotated[int, Query(ge=1, le=MAX_FRAMES)] = 100,
) -> EpisodeFrames:  # fmt: skip
    run = get_run_or_404(session, run_id)
    return EpisodeFrames.model_validate(episode_frames(run.run_dir, episode, start, count))
