"""Caption, label and override rows written straight into the test database (as ingest would)."""

import hashlib
from typing import Any

from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.db.models import Caption, Label, LabelOverride
from backend.db.session import make_session_factory
from backend.services.prompts import production_version


def add_captions(client: TestClient, seen_by_text: dict[str, int]) -> dict[str, int]:
    """Insert captions with their total counts; returns their ids by text."""
    with make_session_factory(client.app.state.engine)() as session:
        rows = [
            Caption(text=text, hash=hashlib.sha256(text.encode()).hexdigest(), seen=seen)
            for text, seen in seen_by_text.items()
        ]
        session.add_all(rows)
        session.commit()
        return {row.text: row.id for row in rows}


def add_label(
    client: TestClient,
    caption_id: int,
    prompt_version_id: int,
    value: float | None,
    model: str = "test-model",
    run_id: int | None = None,
) -> int:
    """An LLM label; ``None`` is a parse failure."""
    with make_session_factory(client.app.state.engine)() as session:
        label = Label(
            caption_id=caption_id,
            prompt_version_id=prompt_version_id,
            model=model,
            value=value,
            raw_response="<label>FOO</label>" if value is not None else "no idea",
            parse_status="ok" if value is not None else "parse_failure",
            latency_ms=12.5,
            run_id=run_id,
        )
        session.add(label)
        if value is not None:  # as ingest keeps it
            session.get_one(Caption, caption_id).labelled = True
        session.commit()
        return label.id


def add_override(client: TestClient, caption_id: int, prompt_version_id: int, value: float) -> None:
    with make_session_factory(client.app.state.engine)() as session:
        session.add(
            LabelOverride(
                caption_id=caption_id,
                prompt_version_id=prompt_version_id,
                value=value,
                author="test",
            )
        )
        session.commit()


def label_version(client: TestClient, goal: str = "default", kind: str = "label") -> int:
    """The newest seeded version of (goal, kind)."""
    with make_session_factory(client.app.state.engine)() as session:
        return production_version(session, goal, kind).id


def override_caption(
    client: TestClient, caption: str, version: int, value: float, **fields: Any
) -> int:
    with make_session_factory(client.app.state.engine)() as session:
        caption_id = session.scalar(select(Caption.id).where(Caption.text == caption))
        override = LabelOverride(
            caption_id=caption_id, prompt_version_id=version, value=value, author="test", **fields
        )
        session.add(override)
        session.commit()
        return override.id
