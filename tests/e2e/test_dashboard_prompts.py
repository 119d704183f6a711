"""The dashboard's Captions and Prompts pages in Debian's Chromium (playwright-core), against
`oni serve` with the real embedded LLM: search a caption and override its label; edit a prompt,
try the draft, save it and see the diff, and the captions whose labels changed.

The flows are frontend/e2e/*.mjs; they save docs/screenshots/{captions,prompts}*.png at 1280×800.
"""

import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from sqlalchemy import create_engine, select

from backend.db.models import Caption, Goal, Label, PromptVersion
from backend.db.session import make_session_factory
from backend.services.ingest import caption_hash
from backend.settings import REPO_ROOT
from tests.support.backend_process import BackendProcess
from tests.support.dashboard_flow import require_browser, run_flow
from tests.support.ports import free_port
from trainer.llm_server import ServerProcess

FLOW_TIMEOUT_S = 240
SCREENSHOTS = REPO_ROOT / "docs" / "screenshots"
NEWT = "You kill the newt!"
# The raw answer of NEWT's label: shown as text in the browser, never run.
INJECTED = "<script>window.__oniInjected = true</script> Killing is progress. <label>FOO</label>"
COMBAT_MARKER = "Count only kills as helpful."
SEEN = {
    "Welcome to NetHack!": 500,
    "It's a wall.": 300,
    NEWT: 120,
    "You hear some noises.": 60,
    "The newt bites!": 40,
}


@pytest.fixture(scope="module", autouse=True)
def _browser_ready() -> None:
    require_browser()


@pytest.fixture
def backend(tmp_path: Path, llm_server: ServerProcess) -> Iterator[BackendProcess]:
    process = BackendProcess(
        tmp_path, free_port(), "--no-demo", ONI_LLM_URL=llm_server.url,
        ONI_LLM_MODEL=llm_server.model,
    )  # fmt: skip
    with process:
        yield process


def _label(caption_id: int, version_id: int, model: str, value: float, raw: str) -> Label:
    return Label(
        caption_id=caption_id, prompt_version_id=version_id, model=model, value=value,
        raw_response=raw, parse_status="ok", latency_ms=850.0,
    )  # fmt: skip


def _seed(backend: BackendProcess, data_dir: Path, model: str, admin: dict[str, str]) -> int:
    """Captions with LLM labels (as ingest would write them), and a second combat label version
    whose label of NEWT differs from its parent's. Returns default's label version id."""
    versions = httpx.get(f"{backend.url}/api/prompt-versions", params={"kind": "label"}).json()
    by_goal = {v["goal"]: v for v in versions}
    combat_v2 = httpx.post(
        f"{backend.url}/api/prompt-versions",
        json={
            "parent_id": by_goal["combat"]["id"],
            "template": f"{by_goal['combat']['template']}\n{COMBAT_MARKER}",
            "note": "e2e seed",
        },
        headers=admin,
    )
    assert combat_v2.status_code == 201, combat_v2.text
    engine = create_engine(f"sqlite:///{data_dir / 'oni.db'}")
    try:
        with make_session_factory(engine)() as session:
            rows = [Caption(text=t, hash=caption_hash(t), seen=n) for t, n in SEEN.items()]
            session.add_all(rows)
            session.flush()
            ids = {row.text: row.id for row in rows}
            default, combat = by_goal["default"]["id"], by_goal["combat"]["id"]
            session.add_all(
                [
                    _label(ids[NEWT], default, model, 1.0, INJECTED),
                    _label(ids["It's a wall."], default, model, 0.0, "<label>BAR</label>"),
                    _label(ids[NEWT], combat, model, 0.0, "<label>BAR</label>"),
                    _label(ids[NEWT], combat_v2.json()["id"], model, 1.0, "<label>FOO</label>"),
                ]
            )
            session.commit()
    finally:
        engine.dispose()
    return default


def test_override_a_caption_and_edit_a_prompt(
    backend: BackendProcess, tmp_path: Path, llm_server: ServerProcess
) -> None:
    started = time.time()
    admin = backend.token("admin")
    token = admin["Authorization"].removeprefix("Bearer ")
    default_version = _seed(backend, tmp_path, llm_server.model, admin)

    run_flow(
        "override_caption", backend, tmp_path, NEWT, "newt", token=token, timeout_s=FLOW_TIMEOUT_S
    )
    (override,) = httpx.get(f"{backend.url}/api/overrides").json()
    newt_id = httpx.get(f"{backend.url}/api/captions", params={"q": NEWT}).json()["items"][0]["id"]
    assert (override["caption_id"], override["prompt_version_id"]) == (newt_id, default_version)
    assert override["value"] == 0.0
    assert override["note"] == "e2e: a kill is not progress here"

    added = "Be strict: only real progress is helpful."
    output = run_flow(
        "edit_prompt", backend, tmp_path, added, "combat", COMBAT_MARKER,
        token=token, timeout_s=FLOW_TIMEOUT_S,
    )  # fmt: skip
    assert "try it: 2 captions labelled" in output
    versions = httpx.get(
        f"{backend.url}/api/prompt-versions", params={"goal": "default", "kind": "label"}
    ).json()
    newest, parent = versions[0], versions[1]
    assert (newest["version"], newest["parent_id"], newest["note"]) == (
        2,
        parent["id"],
        "e2e: stricter",
    )
    assert newest["template"] == f"{parent['template']}\n{added}"
    # Trying the draft saved nothing: only the edit and the seeded labels are in SQL.
    engine = create_engine(f"sqlite:///{tmp_path / 'oni.db'}")
    try:
        with make_session_factory(engine)() as session:
            assert len(session.scalars(select(Label.id)).all()) == 4
            goals = session.scalars(select(Goal.name)).all()
            assert len(session.scalars(select(PromptVersion.id)).all()) == 2 * len(goals) + 2
    finally:
        engine.dispose()

    for name in ("captions", "prompts", "prompts-try", "prompts-diff"):
        shot = SCREENSHOTS / f"{name}.png"
        assert shot.is_file() and shot.stat().st_mtime >= started, f"{shot} not saved by this run"
