"""Self-test of the misbehaving LLM server double: each mode does what it says."""

import json
import math
import threading
import time
from collections.abc import Iterator

import httpx
import pytest

from tests.doubles.misbehaving_llm_server import MODES, MisbehavingLLMServer

LABEL_TEMPLATE = (
    "I prefer agents that maximize their gold.\n"
    'Please rate this message: {"{caption}"}\n\n'
    "Constraint: respond with <label> [FOO/BAR] </label>"
)
PAIR_PROMPT = (
    'Prefer gold.\n{\n"description_1":\n"You see here 3 gold pieces."\n}\n\n'
    '{\n"description_2":\n"You kill the newt!"\n}'
)


@pytest.fixture(scope="module")
def server() -> Iterator[MisbehavingLLMServer]:
    with MisbehavingLLMServer() as s:
        yield s


@pytest.fixture
def llm(server: MisbehavingLLMServer) -> Iterator[MisbehavingLLMServer]:
    server.mode, server.delay_s = "ok", 0.3
    server.requests, server.prompts = 0, []
    yield server
    server.mode = "ok"


def complete(
    llm: MisbehavingLLMServer, prompt: str | list[str], timeout: float = 5.0, **extra: object
) -> httpx.Response:
    body = {"model": "m", "prompt": prompt, "max_tokens": 8, "temperature": 0.0, **extra}
    return httpx.post(f"{llm.url}/completions", json=body, timeout=timeout)


def test_ok_generate_labels_depend_on_the_caption(llm: MisbehavingLLMServer) -> None:
    prompts = [
        "You see here 5 Gold pieces.",
        "That door is closed.",
        LABEL_TEMPLATE.replace("{caption}", "That door is closed."),
        LABEL_TEMPLATE.replace("{caption}", "5 gold pieces."),
    ]
    response = complete(llm, prompts)
    assert response.status_code == 200
    body = response.json()
    assert body["object"] == "text_completion" and body["model"] == "m" and "usage" in body
    choices = body["choices"]
    assert [c["index"] for c in choices] == [0, 1, 2, 3]
    assert [c["text"].rsplit("<label>", 1)[1] for c in choices] == [
        " FOO </label>",
        " BAR </label>",
        " BAR </label>",
        " FOO </label>",
    ]
    assert all(c["text"].startswith("<knowledge>") for c in choices)
    assert all(c["finish_reason"] == "stop" and c["logprobs"] is None for c in choices)


def test_ok_score_mode_returns_legacy_logprobs(llm: MisbehavingLLMServer) -> None:
    prompts = ["gold here\n<label>", "a newt\n<label>"]
    choices = complete(llm, prompts, logprobs=5).json()["choices"]
    assert [c["text"] for c in choices] == [" FOO", " BAR"]
    foo, bar = (c["logprobs"] for c in choices)
    assert foo["tokens"] == [" FOO"] and foo["text_offset"] == [0]
    assert foo["token_logprobs"] == [pytest.approx(math.log(0.9))]
    assert foo["top_logprobs"][0] == pytest.approx(
        {" FOO": math.log(0.9), " BAR": math.log(0.1), " [": -5.0}
    )
    assert bar["top_logprobs"][0] == pytest.approx(
        {" FOO": math.log(0.1), " BAR": math.log(0.9), " [": -5.0}
    )


def test_ok_pair_prefers_the_gold_description(llm: MisbehavingLLMServer) -> None:
    swapped = PAIR_PROMPT.replace("You see here 3 gold pieces.", "X").replace(
        "You kill the newt!", "You see here 3 gold pieces."
    )
    choices = complete(llm, [PAIR_PROMPT, swapped]).json()["choices"]
    assert choices[0]["text"].endswith('("best_description": 1)')
    assert choices[1]["text"].endswith('("best_description": 2)')


def test_ok_chat_and_models(llm: MisbehavingLLMServer) -> None:
    messages = [
        {"role": "system", "content": "gold is good"},
        {"role": "user", "content": "That door is closed."},
    ]
    response = httpx.post(f"{llm.url}/chat/completions", json={"model": "m", "messages": messages})
    choice = response.json()["choices"][0]
    assert choice["index"] == 0 and choice["finish_reason"] == "stop"
    assert choice["message"]["role"] == "assistant"
    assert choice["message"]["content"].endswith("<label> BAR </label>")
    assert llm.prompts == ["That door is closed."]
    assert httpx.get(f"{llm.url}/models").json()["data"][0]["id"] == "test-model"


def test_http500(llm: MisbehavingLLMServer) -> None:
    llm.mode = "http500"
    response = complete(llm, "gold")
    assert response.status_code == 500 and "error" in response.json()


def test_fail_next_fails_exactly_that_many_requests(llm: MisbehavingLLMServer) -> None:
    llm.fail_next(2)
    assert [complete(llm, "gold").status_code for _ in range(3)] == [500, 500, 200]
    assert llm.failing_left == 0 and llm.mode == "ok"


def test_timeout_never_answers(llm: MisbehavingLLMServer) -> None:
    llm.mode = "timeout"
    with pytest.raises(httpx.ReadTimeout):
        complete(llm, "gold", timeout=0.3)


def test_slow_answers_after_the_delay(llm: MisbehavingLLMServer) -> None:
    llm.mode = "slow"
    started = time.monotonic()
    response = complete(llm, "gold\n<label>", logprobs=2)
    assert time.monotonic() - started >= llm.delay_s
    assert response.json()["choices"][0]["text"] == " FOO"


def test_garbage_has_no_label_and_no_foo_bar_logprobs(llm: MisbehavingLLMServer) -> None:
    llm.mode = "garbage"
    choices = complete(llm, ["gold", PAIR_PROMPT, "gold\n<label>"], logprobs=5).json()["choices"]
    for choice in choices:
        assert "<label>" not in choice["text"] and "best_description" not in choice["text"]
    top = choices[2]["logprobs"]["top_logprobs"][0]
    assert not {" FOO", " BAR", "FOO", "BAR"} & set(top)


def test_truncated_is_invalid_json(llm: MisbehavingLLMServer) -> None:
    llm.mode = "truncated"
    response = complete(llm, "gold")
    assert response.status_code == 200
    assert response.headers["content-type"] == "application/json"
    with pytest.raises(json.JSONDecodeError):
        response.json()


def test_counters_cover_every_mode(llm: MisbehavingLLMServer) -> None:
    for mode in MODES:
        llm.mode = mode
        try:
            complete(llm, [f"{mode} a", f"{mode} b"], timeout=0.5)
        except httpx.TimeoutException:
            assert mode == "timeout"
    assert llm.requests == len(MODES)
    assert llm.prompts == [f"{m} {x}" for m in MODES for x in "ab"]


def test_unknown_mode_is_refused(llm: MisbehavingLLMServer) -> None:
    with pytest.raises(ValueError, match="unknown mode"):
        llm.mode = "flaky"


def test_stop_refuses_connections_and_start_reuses_the_port() -> None:
    server = MisbehavingLLMServer(mode="timeout")
    server.start()
    url = server.url
    assert url.startswith("http://127.0.0.1:") and url.endswith("/v1")
    outcome: list[object] = []

    def waiting_client() -> None:
        try:
            outcome.append(complete(server, "gold", timeout=5.0).status_code)
        except httpx.HTTPError as error:
            outcome.append(error)

    client = threading.Thread(target=waiting_client)
    client.start()
    while server.requests == 0:
        time.sleep(0.01)
    # A request that is never answered must not hold stop() up, nor its client.
    started = time.monotonic()
    server.stop()
    client.join(timeout=5.0)
    assert time.monotonic() - started < 2 and len(outcome) == 1
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"{url}/models", timeout=1.0)
    server.mode = "ok"
    with server:
        assert server.url == url
        assert httpx.get(f"{url}/models").status_code == 200
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"{url}/models", timeout=1.0)
