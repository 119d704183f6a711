"""POST /api/runs/import: a run trained outside the backend joins it (`oni import DIR`)."""

import shutil
from pathlib import Path

from fastapi import APIRouter, HTTPException, status

from backend.api.deps import AutomationToken, SessionDep, SettingsDep
from backend.schemas.imports import RunImport, RunImported
from backend.services.run_import import import_run
from backend.services.run_views import run_outs

router = APIRouter(prefix="/runs", tags=["runs"])


@router.post("/import", response_model=RunImported, status_code=status.HTTP_201_CREATED)
def import_a_run(
    body: RunImport, session: SessionDep, settings: SettingsDep, token: AutomationToken
) -> RunImported:
    """A finished run with its config, prompt and (from ``path``) files; its records follow
    through ``POST /api/runs/{id}/ingest`` with the token this returns."""
    if body.path is not None and token.role != "admin":
        # The backend reads the path with its own rights: reading its host's files is the admin's.
        raise HTTPException(
            status.HTTP_403_FORBIDDEN, "importing files (path) needs the admin role"
        )
    run, secret, created = import_run(session, body, settings)
    try:
        session.commit()
    except Exception:
        if body.path is not None and run.run_dir:
            shutil.rmtree(Path(run.run_dir), ignore_errors=True)
        raise
    return RunImported(
        run=run_outs(session, [run])[0], token=secret,
        files="copied" if body.path is not None else "none", prompt_version_created=created,
    )  # fmt: skip
