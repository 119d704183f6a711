"""`oni llm serve` and the `llm_server` fixture against the real embedded llama.cpp server."""

import contextlib
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from tests.support.ports import free_port
from trainer.llm_server import (
    EMBEDDED_MODEL_NAME,
    VLLM_BIN_ENV,
    LLMServerError,
    ServerProcess,
    vllm_executable,
    wait_until_ready,
)

ONI = [sys.executable, "-m", "backend.cli"]

# The completions-mode labelling prompt: the model's next token after `<label>` is the label.
LABEL_PROMPT = (
    "<|im_start|>user\nRate this NetHack message as FOO (helpful) or BAR (not): "
    '"You kill the newt!"\n<|im_end|>\n<|im_start|>assistant\n<label>'
)


@pytest.mark.timeout(60)
def test_oni_llm_serve_answers_models_and_completion_logprobs(tmp_path: Path) -> None:
    port = free_port()
    url = f"http://127.0.0.1:{port}/v1"
    log_path = tmp_path / "llm.log"
    with log_path.open("wb") as log:
        server = subprocess.Popen(
            [*ONI, "llm", "serve", "--port", str(port)], stdout=log, stderr=subprocess.STDOUT
        )
    try:
        try:
            wait_until_ready(url, 45, server)
        except (RuntimeError, TimeoutError) as err:
            pytest.fail(f"{err}\n{log_path.read_text(errors='replace')}")

        models = httpx.get(f"{url}/models", timeout=10).json()
        assert [m["id"] for m in models["data"]] == [EMBEDDED_MODEL_NAME]

        response = httpx.post(
            f"{url}/completions",
            json={
                "model": EMBEDDED_MODEL_NAME,
                "prompt": LABEL_PROMPT,
                "max_tokens": 3,
                "temperature": 0,
                "logprobs": 10,
            },
            timeout=30,
        )
        assert response.status_code == 200, response.text
        logprobs = response.json()["choices"][0]["logprobs"]
        top = logprobs["top_logprobs"]
        assert top and all(isinstance(alternatives, dict) and alternatives for alternatives in top)
        assert all(value <= 0 for value in top[0].values())
    finally:
        # `oni llm serve` execs the server, so this SIGTERM reaches llama.cpp's uvicorn directly.
        server.terminate()
        server.wait(timeout=15)


@pytest.mark.timeout(60)
def test_llm_server_fixture_chat_uses_the_gguf_chat_template(llm_server: ServerProcess) -> None:
    assert llm_server.url.endswith("/v1")
    response = httpx.post(
        f"{llm_server.url}/chat/completions",
        json={
            "model": llm_server.model,
            "messages": [{"role": "user", "content": "Say hello."}],
            "max_tokens": 8,
            "temperature": 0.1,
        },
        timeout=30,
    )
    assert response.status_code == 200, response.text
    message = response.json()["choices"][0]["message"]
    assert message["role"] == "assistant"
    # ChatML markers in the text would mean the template was not applied.
    assert isinstance(message["content"], str) and "<|im_start|>" not in message["content"]


def test_oni_llm_serve_vllm_not_installed_exits_2(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(VLLM_BIN_ENV, raising=False)
    with contextlib.suppress(LLMServerError):
        pytest.skip(f"vLLM is installed: {vllm_executable()}")
    result = subprocess.run(
        [*ONI, "llm", "serve", "--engine", "vllm", "--model", "meta-llama/Llama-3.1-8B-Instruct"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert "--engine vllm" in result.stderr
    assert "make vllm" in result.stderr and VLLM_BIN_ENV in result.stderr


def test_oni_llm_serve_missing_vllm_bin_exits_2(tmp_path: Path) -> None:
    absent = tmp_path / "absent" / "vllm"
    result = subprocess.run(
        [*ONI, "llm", "serve", "--engine", "vllm", "--model", "m", "--vllm-bin", str(absent)],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert f"--vllm-bin: {absent}" in result.stderr


def test_oni_llm_serve_missing_gguf_exits_2(tmp_path: Path) -> None:
    result = subprocess.run(
        [*ONI, "llm", "serve", "--model", str(tmp_path / "absent.gguf")],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert "--model" in result.stderr and "absent.gguf" in result.stderr
