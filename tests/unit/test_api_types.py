"""The dashboard's wire types (frontend/src/generated/openapi.ts) are the backend's OpenAPI schema
as it is now: a schema changed in backend/schemas/ without `make api-types` fails here."""

import json
import subprocess
from pathlib import Path

from backend.app import create_app
from backend.cli import main
from backend.settings import REPO_ROOT

FRONTEND = REPO_ROOT / "frontend"
GENERATED = FRONTEND / "src" / "generated" / "openapi.ts"


def test_the_generated_types_match_the_backends_schema(tmp_path: Path) -> None:
    assert (FRONTEND / "node_modules" / ".bin" / "openapi-typescript").exists(), (
        "frontend/node_modules is not installed: run `make install`"
    )
    schema = tmp_path / "openapi.json"
    assert main(["openapi", "--out", str(schema)]) == 0  # what `make api-types` feeds the generator
    fresh = tmp_path / "openapi.ts"
    subprocess.run(
        ["npm", "run", "--silent", "api-types", "--", str(schema), "-o", str(fresh)],
        cwd=FRONTEND, check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    assert fresh.read_text() == GENERATED.read_text(), (
        f"{GENERATED.relative_to(REPO_ROOT)} is stale: run `make api-types` and commit it"
    )


def test_oni_openapi_writes_the_schema_the_app_serves(tmp_path: Path) -> None:
    out = tmp_path / "openapi.json"
    assert main(["openapi", "--out", str(out)]) == 0
    assert json.loads(out.read_text()) == create_app().openapi()
