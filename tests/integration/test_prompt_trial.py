"""Trying a draft prompt (``POST /api/prompt-versions/try``) against the real embedded LLM server
(llama.cpp + SmolLM2) on both databases: captions sampled from SQL or given, labels parsed as a
run's annotator parses them, and nothing saved."""

import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend.app import create_app
from backend.db.models import Label, PromptVersion
from backend.db.session import make_session_factory
from tests.support.api import issue_token
from tests.support.caption_rows import add_captions, add_label, label_version
from tests.support.databases import make_settings
from tests.support.ports import free_port
from trainer.llm_server import ServerProcess

DRAFT = (
    "Is this message good for the agent? {caption}\nAnswer <label>FOO</label> or <label>BAR</label>"
)


@pytest.fixture
def llm_client(
    database_url: str, tmp_path: Path, llm_server: ServerProcess
) -> Iterator[TestClient]:
    settings = make_settings(
        database_url, tmp_path, llm_url=llm_server.url, llm_model=llm_server.model
    )
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def _count(client: TestClient, column) -> int:
    with make_session_factory(client.app.state.engine)() as session:
        return session.scalar(select(func.count(column)))


def _try(client: TestClient, headers: dict[str, str], **body: object):
    return client.post(
        "/api/prompt-versions/try",
        json={"goal": "default", "template": DRAFT, **body},
        headers=headers,
        timeout=150,
    )


def test_sampled_captions_are_the_most_seen_and_nothing_is_saved(llm_client: TestClient) -> None:
    admin = issue_token(llm_client, "admin")
    ids = add_captions(llm_client, {"It's a wall.": 3, "You kill the newt!": 50, "Hello.": 9})
    current = label_version(llm_client)
    model = llm_client.app.state.settings.llm_model
    add_label(llm_client, ids["You kill the newt!"], current, 1.0, model=model)
    labels, versions = _count(llm_client, Label.id), _count(llm_client, PromptVersion.id)

    response = _try(llm_client, admin, sample=2, mode="score")

    assert response.status_code == 200, response.text
    body = response.json()
    assert (body["model"], body["mode"], body["timed_out"]) == (model, "score", False)
    assert body["current_version_id"] == current
    newt, hello = body["results"]
    assert (newt["caption"], newt["seen"]) == ("You kill the newt!", 50)
    assert (hello["caption"], hello["seen"]) == ("Hello.", 9)
    for result in body["results"]:
        # Score mode reads P(FOO) from the first token's log-probabilities: always a soft label.
        assert result["parse_status"] == "ok", result
        assert 0.0 <= result["label"] <= 1.0
        assert result["latency_ms"] > 0
        assert result["raw"]
    assert (newt["current_label"], newt["current_parse_status"]) == (1.0, "ok")
    assert (hello["current_label"], hello["current_parse_status"]) == (None, None)
    assert _count(llm_client, Label.id) == labels
    assert _count(llm_client, PromptVersion.id) == versions


def test_given_captions_in_generate_mode_keep_their_text(llm_client: TestClient) -> None:
    admin = issue_token(llm_client, "admin")
    # Braces and markup in a caption are inserted verbatim and never rendered again.
    captions = ["You see here a {caption} scroll.", "<script>alert(1)</script>"]
    response = _try(llm_client, admin, captions=captions, max_tokens=48, system_prompt="Judge.")

    assert response.status_code == 200, response.text
    results = response.json()["results"]
    assert [r["caption"] for r in results] == captions
    for result in results:
        assert result["parse_status"] in ("ok", "parse_failure"), result
        assert result["raw"], result
        assert result["seen"] is None  # not in SQL
        if result["parse_status"] == "ok":
            assert result["label"] in (0.0, 1.0)
        else:
            assert result["label"] is None


def test_the_deadline_answers_with_what_came_back(llm_client: TestClient) -> None:
    admin = issue_token(llm_client, "admin")
    # A few tokens only: the server finishes the abandoned request quickly for the next test.
    response = _try(
        llm_client, admin, captions=["You hear a door open."], timeout_s=0.01, max_tokens=4
    )
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["timed_out"] is True
    (result,) = body["results"]
    assert (result["parse_status"], result["label"], result["latency_ms"]) == (
        "no_answer",
        None,
        None,
    )


def _error(response, status: int) -> str:
    assert response.status_code == status, response.text
    (error,) = response.json()["detail"]
    return error["loc"][-1]


def test_bad_drafts_are_refused_naming_the_field(client: TestClient) -> None:
    admin = issue_token(client, "admin")
    assert _error(_try(client, admin, template="No placeholder here"), 422) == "template"
    assert _error(_try(client, admin, template="{caption} {caption_1}"), 422) == "template"
    assert _error(_try(client, admin, goal="nope"), 404) == "goal"
    assert _error(_try(client, admin, sample=21), 422) == "sample"
    assert _error(_try(client, admin, captions=[]), 422) == "captions"
    assert _error(_try(client, admin, kind="pair"), 422) == "kind"
    assert _error(_try(client, admin, timeout_s=0), 422) == "timeout_s"
    both = _try(client, admin, captions=["a"], sample=1)
    assert both.status_code == 422 and "not both" in both.text
    assert _error(_try(client, admin, extra=1), 422) == "extra"


def test_only_admins_may_try(client: TestClient) -> None:
    assert _try(client, {}).status_code == 401
    assert _try(client, issue_token(client, "automation")).status_code == 403


def test_no_llm_configured_is_a_503_naming_llm_url(client: TestClient) -> None:
    response = _try(client, issue_token(client, "admin"), captions=["Hello."])
    assert response.status_code == 503, response.text
    assert "llm_url" in response.json()["detail"]


def test_a_busy_llm_is_waited_for_not_called_down(sqlite_url: str, tmp_path: Path) -> None:
    """A server that takes the connection and does not answer at once (llama.cpp while a run
    annotates) is busy: the trial waits its turn until its own timeout and says so, not a 503."""
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(16)
        url = f"http://127.0.0.1:{silent.getsockname()[1]}/v1"
        settings = make_settings(sqlite_url, tmp_path, llm_url=url, llm_probe_timeout_s=0.5)
        with TestClient(create_app(settings)) as client:
            response = _try(client, issue_token(client, "admin"), captions=["Hello."], timeout_s=2)
    assert response.status_code == 200, response.text
    body = response.json()
    assert (body["server_busy"], body["timed_out"]) == (True, True)
    assert body["results"][0]["parse_status"] == "no_answer"


def test_an_unreachable_llm_is_a_503_naming_it(sqlite_url: str, tmp_path: Path) -> None:
    url = f"http://127.0.0.1:{free_port()}/v1"
    with TestClient(create_app(make_settings(sqlite_url, tmp_path, llm_url=url))) as client:
        admin = issue_token(client, "admin")
        # Sampling comes first: with no caption in SQL, the request itself is what is wrong.
        assert _error(_try(client, admin), 422) == "sample"
        response = _try(client, admin, captions=["Hello."])
    assert response.status_code == 503, response.text
    assert url in response.json()["detail"] and "llm_url" in response.json()["detail"]
