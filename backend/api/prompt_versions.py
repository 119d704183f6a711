"""Prompt versions: listed, read, created and compared; never updated or deleted (runs pin
them)."""

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status

from backend.api.deps import AdminToken, SessionDep, SettingsDep
from backend.api.errors import field_error
from backend.db.models import PromptVersion
from backend.schemas.captions import ChangedLabelsPage, ChangedLabelsQuery
from backend.schemas.common import Id, PromptKind
from backend.schemas.prompt_diff import PromptDiff
from backend.schemas.prompts import (
    PromptTrialIn,
    PromptTrialOut,
    PromptVersionCreate,
    PromptVersionOut,
)
from backend.services.captions import changed_labels
from backend.services.prompt_trial import LLMUnavailable, try_prompt
from backend.services.prompts import (
    create_version,
    diff_versions,
    list_versions_of,
    production_ids,
    promote,
)

router = APIRouter(prefix="/prompt-versions", tags=["prompts"])


def _outs(session: SessionDep, versions: list[PromptVersion]) -> list[PromptVersionOut]:
    production = production_ids(session)
    return [
        PromptVersionOut.model_validate(v).model_copy(update={"production": v.id in production})
        for v in versions
    ]


@router.get("", response_model=list[PromptVersionOut])
def list_versions(
    session: SessionDep,
    goal: Annotated[str | None, Query(max_length=64)] = None,
    kind: PromptKind | None = None,
) -> list[PromptVersionOut]:
    return _outs(session, list_versions_of(session, goal, kind))


def _version(session: SessionDep, version_id: int) -> PromptVersion:
    version = session.get(PromptVersion, version_id)
    if version is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"prompt version {version_id} not found")
    return version


@router.get("/{version_id}", response_model=PromptVersionOut)
def get_version(version_id: Id, session: SessionDep) -> PromptVersionOut:
    return _outs(session, [_version(session, version_id)])[0]


def _against(session: SessionDep, against: int) -> PromptVersion:
    version = session.get(PromptVersion, against)
    if version is None:
        raise field_error(404, "query", "against", f"prompt version {against} not found")
    return version


@router.get("/{version_id}/diff", response_model=PromptDiff)
def diff(
    version_id: Id,
    session: SessionDep,
    against: Annotated[int | None, Query(ge=1, description="default: the parent")] = None,
) -> PromptDiff:
    version = _version(session, version_id)
    if against is None:
        if version.parent_id is None:
            raise field_error(
                422, "query", "against", f"prompt version {version_id} has no parent; give one"
            )
        against = version.parent_id
    return diff_versions(version, _against(session, against))


@router.get("/{version_id}/changed-labels", response_model=ChangedLabelsPage)
def changed(
    version_id: Id, query: Annotated[ChangedLabelsQuery, Query()], session: SessionDep
) -> ChangedLabelsPage:
    """Captions whose label under this version differs (helpful, not, or no label) from their
    label under ``against`` by the same model; most seen first."""
    _version(session, version_id)
    _against(session, query.against)
    return changed_labels(session, version_id, query.against, query.model, query)


@router.post("", response_model=PromptVersionOut, status_code=status.HTTP_201_CREATED)
def create(body: PromptVersionCreate, session: SessionDep, token: AdminToken) -> PromptVersionOut:
    """A saved version is not what launches use until promoted (a goal's first one is)."""
    version = create_version(session, body, author=token.name)
    session.commit()
    return _outs(session, [version])[0]


@router.post("/{version_id}/promote", response_model=PromptVersionOut)
def promote_version(version_id: Id, session: SessionDep, token: AdminToken) -> PromptVersionOut:
    """Launches of this goal and kind that name no version pin this one from now on; promoting
    an older version rolls back. Runs already launched keep the version they pinned."""
    version = _version(session, version_id)
    promote(session, version, author=token.name)
    session.commit()
    return _outs(session, [version])[0]


@router.post("/try", response_model=PromptTrialOut)
def try_draft(
    body: PromptTrialIn, session: SessionDep, settings: SettingsDep, _token: AdminToken
) -> PromptTrialOut:
    """Label captions with a draft through the configured LLM, as a run's annotator would;
    nothing is saved. 503 when no LLM server is configured or it does not answer."""
    try:
        return try_prompt(session, body, settings)
    except LLMUnavailable as err:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, str(err)) from err
