"""A run's files: list them, download one. Both need a token (automation or admin): a run's
checkpoints and logs are its owner's data once a deployment is shared."""

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

from backend.api.deps import AutomationToken, SessionDep, get_run_or_404
from backend.schemas.common import Id
from backend.schemas.run_files import RunFileOut, RunFiles
from backend.services.errors import FieldError
from backend.services.run_files import list_files, run_file, tensorboard_command

router = APIRouter(prefix="/runs", tags=["runs"])


@router.get("/{run_id}/files", response_model=RunFiles)
def files(run_id: Id, session: SessionDep, _token: AutomationToken) -> RunFiles:
    run = get_run_or_404(session, run_id)
    if run.run_dir is None:
        return RunFiles(run_id=run_id, run_dir=None, tensorboard=None, files=[], truncated=False)
    run_dir = Path(run.run_dir)
    found, truncated = list_files(run_dir)
    return RunFiles(
        run_id=run_id, run_dir=str(run_dir), tensorboard=tensorboard_command(run_dir),
        files=[RunFileOut.model_validate(f) for f in found], truncated=truncated,
    )  # fmt: skip


@router.get("/{run_id}/files/{path:path}", response_class=FileResponse)
def download(run_id: Id, path: str, session: SessionDep, _token: AutomationToken) -> FileResponse:
    run = get_run_or_404(session, run_id)
    if run.run_dir is None:
        raise FieldError("path", f"run {run_id} has no run directory", 404)
    found = run_file(Path(run.run_dir), path)
    return FileResponse(found, filename=found.name)
