"""The dashboard escapes caption and raw-answer text: in Debian's Chromium, a caption and an LLM
answer made of HTML and script show as text on the Captions page, and nothing of them runs
(frontend/e2e/escape_html.mjs; screenshot docs/screenshots/escaping.png)."""

from pathlib import Path

from sqlalchemy import create_engine, select

from backend.db.models import Caption, Goal, Label, PromptVersion
from backend.db.session import make_session_factory
from backend.services.ingest import caption_hash
from tests.support.backend_process import BackendProcess
from tests.support.dashboard_flow import require_browser, run_flow
from tests.support.ports import free_port

FLOW_TIMEOUT_S = 120
PAYLOAD = "<img src=x onerror=alert(1)><script>window.__pwned=1</script>"
RAW = f"{PAYLOAD} <label>FOO</label>"


def _seed(data_dir: Path) -> None:
    """The caption and its label, as ingest would have written them."""
    engine = create_engine(f"sqlite:///{data_dir / 'oni.db'}")
    try:
        with make_session_factory(engine)() as session:
            version = session.scalar(
                select(PromptVersion.id).join(Goal)
                .where(Goal.name == "default", PromptVersion.kind == "label")
            )  # fmt: skip
            caption = Caption(text=PAYLOAD, hash=caption_hash(PAYLOAD), seen=7)
            session.add(caption)
            session.flush()
            session.add(Label(
                caption_id=caption.id, prompt_version_id=version, model="test-model", value=1.0,
                raw_response=RAW, parse_status="ok", latency_ms=10.0,
            ))  # fmt: skip
            session.commit()
    finally:
        engine.dispose()


def test_caption_and_raw_answer_markup_renders_as_text(tmp_path: Path) -> None:
    require_browser()
    with BackendProcess(tmp_path, free_port(), "--no-demo") as backend:
        token = backend.oni("token", "create", "--role", "admin")
        _seed(tmp_path)
        output = run_flow(
            "escape_html", backend, tmp_path, PAYLOAD, token=token, timeout_s=FLOW_TIMEOUT_S
        )
    assert "no script ran, no dialog" in output
