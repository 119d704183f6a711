"""A test double of an OpenAI-compatible LLM server that misbehaves on demand.

The annotator client talks to a real LLM server over HTTP; its fault handling (timeouts, retries,
unparseable answers, a server that goes away) can only be tested against a real socket. This
server answers like a vLLM/OpenAI endpoint when ``mode == "ok"`` and fails in one chosen way
otherwise. It records every request so a test can check, for instance, that no caption was sent
twice.

Answers are deterministic so tests can check labels: a prompt mentioning "gold" is labelled FOO,
any other BAR; a pair prompt prefers the description that mentions gold (else description 2).
"""

from __future__ import annotations

import asyncio
import json
import math
import socket
import threading
import time
import uuid
from typing import Any

import uvicorn
from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse, Response

MODES = ("ok", "http500", "timeout", "slow", "garbage", "truncated")

# Our label templates mention gold in their instructions, so only the caption after this
# marker (up to the format constraint) may decide the label.
RATE_MARKER = "Please rate this message:"
CONSTRAINT_MARKER = "Constraint:"

GARBAGE_TEXT = "lorem ipsum FOO/BAR maybe"
GARBAGE_TOP_LOGPROBS = {" lorem": -0.1, " ipsum": -2.5, " [": -5.0}

_POLL_S = 0.02


def label_for(prompt: str) -> str:
    """The label the double gives a label prompt: FOO if its caption mentions gold."""
    text = prompt
    if RATE_MARKER in text:
        text = text.rsplit(RATE_MARKER, 1)[1].split(CONSTRAINT_MARKER, 1)[0]
    return "FOO" if "gold" in text.lower() else "BAR"


def best_description_for(prompt: str) -> int:
    """The description the double prefers in a pair prompt: 1 if it mentions gold, else 2."""
    first = prompt.split("description_1", 1)[1].split("description_2", 1)[0]
    return 1 if "gold" in first.lower() else 2


def _is_score_prompt(prompt: str) -> bool:
    return prompt.rstrip().endswith("<label>")


def _generated_text(prompt: str) -> str:
    head = "<knowledge> NetHack is a roguelike. </knowledge>\n"
    if "description_1" in prompt:
        best = best_description_for(prompt)
        return (
            head
            + f'<analysis> Description {best} helps more. </analysis>\n("best_description": {best})'
        )
    label = label_for(prompt)
    return head + f"<analysis> The message is what it says. </analysis>\n<label> {label} </label>"


def _score_logprobs(label: str) -> dict[str, Any]:
    likely, unlikely = math.log(0.9), math.log(0.1)
    lp_foo, lp_bar = (likely, unlikely) if label == "FOO" else (unlikely, likely)
    return {
        "tokens": [f" {label}"],
        "token_logprobs": [likely],
        "top_logprobs": [{" FOO": lp_foo, " BAR": lp_bar, " [": -5.0}],
        "text_offset": [0],
    }


def _flat_logprobs(text: str) -> dict[str, Any]:
    # Generated text is not scored; one certain token keeps the shape valid for clients that ask.
    return {
        "tokens": [text],
        "token_logprobs": [0.0],
        "top_logprobs": [{text: 0.0}],
        "text_offset": [0],
    }


def _completion_choice(
    index: int, prompt: str, logprobs: int | None, garbage: bool
) -> dict[str, Any]:
    score = _is_score_prompt(prompt)
    if garbage:
        text = " lorem" if score else GARBAGE_TEXT
        lp = {
            "tokens": [text],
            "token_logprobs": [-0.1],
            "top_logprobs": [GARBAGE_TOP_LOGPROBS],
            "text_offset": [0],
        }
    elif score:
        label = label_for(prompt)
        text, lp = f" {label}", _score_logprobs(label)
    else:
        text = _generated_text(prompt)
        lp = _flat_logprobs(text)
    return {
        "index": index,
        "text": text,
        "finish_reason": "stop",
        "logprobs": lp if logprobs is not None else None,
    }


def _usage(prompts: list[str], texts: list[str]) -> dict[str, int]:
    # Word counts stand in for tokens; clients only read these for bookkeeping.
    prompt_tokens = sum(len(p.split()) for p in prompts)
    completion_tokens = sum(len(t.split()) for t in texts)
    return {
        "prompt_tokens": prompt_tokens,
        "completion_tokens": completion_tokens,
        "total_tokens": prompt_tokens + completion_tokens,
    }


class MisbehavingLLMServer:
    """An OpenAI-compatible server on 127.0.0.1 in a background thread; see the module docstring.

    ``mode`` (one of MODES) and ``delay_s`` may be changed at any time, also while requests are in
    flight. ``requests`` counts HTTP requests to the completion endpoints in every mode;
    ``prompts`` lists every prompt received (for chat, the last user message). GET /v1/models
    always answers, so a client's start-up probe passes and the fault hits the completions.

    A request's mode is fixed when it arrives, so a test that changes ``mode`` while a request is
    being answered does not change that answer. ``fail_next`` fails an exact number of requests,
    for tests that must not race the client's retries.
    """

    def __init__(
        self, mode: str = "ok", delay_s: float = 1.0, model: str = "test-model", port: int = 0
    ):
        self.mode = mode
        self.delay_s = delay_s
        self.model = model
        self.port = port
        self.requests = 0
        self.prompts: list[str] = []
        self._failing: tuple[str, int] | None = None  # (mode, requests left) set by fail_next
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None
        self._socket: socket.socket | None = None
        self._app = self._build_app()

    @property
    def mode(self) -> str:
        return self._mode

    @mode.setter
    def mode(self, value: str) -> None:
        if value not in MODES:
            raise ValueError(f"unknown mode {value!r}; expected one of {MODES}")
        self._mode = value

    @property
    def url(self) -> str:
        if not self.port:
            raise RuntimeError("the server has no port yet; call start() first")
        return f"http://127.0.0.1:{self.port}/v1"

    def start(self) -> None:
        """Listen (again) on 127.0.0.1; a restart reuses the port of the first start."""
        if self._thread is not None:
            raise RuntimeError("the server is already running")
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        # Connections the last run closed linger in TIME_WAIT; without this the port stays taken.
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(("127.0.0.1", self.port))
        sock.listen(128)
        self.port = sock.getsockname()[1]
        config = uvicorn.Config(
            self._app,
            log_config=None,
            log_level="warning",
            access_log=False,
            lifespan="off",
            timeout_graceful_shutdown=2,
        )
        self._server = uvicorn.Server(config)
        self._socket = sock
        self._stopping.clear()
        self._thread = threading.Thread(
            target=self._server.run, kwargs={"sockets": [sock]}, name="misbehaving-llm", daemon=True
        )
        self._thread.start()
        deadline = time.monotonic() + 10
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError("the misbehaving LLM server did not start")
            time.sleep(0.01)

    def stop(self) -> None:
        """Stop listening; until the next start() the port refuses connections."""
        if self._thread is None:
            return
        # Wakes the handlers stuck in "timeout" or "slow", which uvicorn would wait for.
        self._stopping.set()
        assert self._server is not None and self._socket is not None
        self._server.should_exit = True
        self._thread.join(timeout=10)
        self._socket.close()
        self._thread = self._server = self._socket = None

    def __enter__(self) -> MisbehavingLLMServer:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    async def _sleep(self, seconds: float) -> None:
        """Sleep, but wake up as soon as stop() is called."""
        deadline = time.monotonic() + seconds
        while not self._stopping.is_set() and time.monotonic() < deadline:
            await asyncio.sleep(min(_POLL_S, max(0.0, deadline - time.monotonic())))

    def fail_next(self, count: int, mode: str = "http500") -> None:
        """Answer the next ``count`` completion requests in ``mode``, then in ``self.mode``."""
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")
        with self._lock:
            self._failing = (mode, count) if count > 0 else None

    @property
    def failing_left(self) -> int:
        """How many of the requests set by ``fail_next`` are still to come."""
        with self._lock:
            return self._failing[1] if self._failing else 0

    def _record(self, prompts: list[str]) -> str:
        """Counts the request and returns the mode it is answered in."""
        with self._lock:
            self.requests += 1
            self.prompts.extend(prompts)
            if self._failing is None:
                return self.mode
            mode, left = self._failing
            self._failing = (mode, left - 1) if left > 1 else None
            return mode

    async def _fault(self, mode: str, ok_body: dict[str, Any]) -> Response:
        """The answer in ``mode``, given what an "ok" answer would be."""
        if mode == "http500":
            error = {
                "message": "the misbehaving LLM server failed on purpose",
                "type": "server_error",
            }
            return JSONResponse({"error": {**error, "code": 500}}, status_code=500)
        if mode == "timeout":
            await self._sleep(math.inf)
            return JSONResponse({"error": {"message": "server stopping"}}, status_code=503)
        if mode == "slow":
            await self._sleep(self.delay_s)
        if mode == "truncated":
            body = json.dumps(ok_body).encode()
            return Response(body[: len(body) // 2], media_type="application/json")
        return JSONResponse(ok_body)

    def _build_app(self) -> FastAPI:
        app = FastAPI()

        @app.get("/v1/models")
        async def models() -> dict[str, Any]:
            return {
                "object": "list",
                "data": [{"id": self.model, "object": "model", "owned_by": "test"}],
            }

        @app.post("/v1/completions")
        async def completions(request: Request) -> Response:
            body = await request.json()
            prompt = body.get("prompt")
            prompts = [prompt] if isinstance(prompt, str) else list(prompt or [])
            mode = self._record(prompts)
            garbage = mode == "garbage"
            choices = [
                _completion_choice(i, p, body.get("logprobs"), garbage)
                for i, p in enumerate(prompts)
            ]
            return await self._fault(
                mode,
                {
                    "id": f"cmpl-{uuid.uuid4().hex}",
                    "object": "text_completion",
                    "created": int(time.time()),
                    "model": body.get("model", self.model),
                    "choices": choices,
                    "usage": _usage(prompts, [c["text"] for c in choices]),
                },
            )

        @app.post("/v1/chat/completions")
        async def chat_completions(request: Request) -> Response:
            body = await request.json()
            users = [
                m.get("content", "") for m in body.get("messages", []) if m.get("role") == "user"
            ]
            prompt = users[-1] if users else ""
            mode = self._record([prompt])
            content = GARBAGE_TEXT if mode == "garbage" else _generated_text(prompt)
            return await self._fault(
                mode,
                {
                    "id": f"chatcmpl-{uuid.uuid4().hex}",
                    "object": "chat.completion",
                    "created": int(time.time()),
                    "model": body.get("model", self.model),
                    "choices": [
                        {
                            "index": 0,
                            "message": {"role": "assistant", "content": content},
                            "finish_reason": "stop",
                        }
                    ],
                    "usage": _usage([prompt], [content]),
                },
            )

        return app
