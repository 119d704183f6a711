"""An OpenAI-compatible LLM client (vLLM, llama.cpp) that survives a misbehaving server.

Every request is retried with exponential backoff when the server is unreachable, times out,
answers 5xx or sends a body that is not a well-formed completion. Consecutive failures open a
circuit breaker: while it is open no request goes out, so a dead server costs nothing; after a
cool-down one probe request is let through, and its success closes the breaker again. That is
how the annotator reconnects by itself when the server comes back.
"""

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import httpx

from trainer.annotator import llm_auth_headers


class ServerUnavailable(Exception):
    """No answer now (down, timing out, 5xx, malformed body, breaker open): try again later."""


class RequestRejected(Exception):
    """The server refused this request (4xx, e.g. a prompt longer than its context): final."""


class CircuitBreaker:
    """Closed -> open after ``threshold`` consecutive failures -> half-open after a cool-down
    (one probe) -> closed on success, or open again with a doubled cool-down on failure."""

    def __init__(
        self,
        threshold: int = 3,
        cooldown_s: float = 1.0,
        max_cooldown_s: float = 30.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.threshold = threshold
        self.base_cooldown_s = cooldown_s
        self.max_cooldown_s = max_cooldown_s
        self.clock = clock
        self.state = "closed"
        self.failures = 0
        self.cooldown_s = cooldown_s
        self.open_until = 0.0
        self.times_opened = 0

    def allow(self) -> bool:
        if self.state == "closed":
            return True
        if self.state == "open" and self.clock() >= self.open_until:
            self.state = "half_open"  # this caller's request is the probe
            return True
        return False

    def wait_s(self) -> float:
        """How long until a request may go out (0 when one may go now)."""
        if self.state == "closed":
            return 0.0
        if self.state == "half_open":
            return 0.05  # a probe is in flight; its outcome decides
        return max(0.0, self.open_until - self.clock())

    def success(self) -> None:
        self.state = "closed"
        self.failures = 0
        self.cooldown_s = self.base_cooldown_s

    def failure(self) -> None:
        self.failures += 1
        if self.state == "half_open":
            self.cooldown_s = min(2 * self.cooldown_s, self.max_cooldown_s)
            self._open()
        elif self.state == "closed" and self.failures >= self.threshold:
            self._open()

    def _open(self) -> None:
        self.state = "open"
        self.open_until = self.clock() + self.cooldown_s
        self.times_opened += 1


@dataclass
class ClientStats:
    requests: int = 0  # HTTP requests sent, retries included
    failed_attempts: int = 0  # of those, the ones that got no usable answer
    rejected: int = 0  # 4xx answers


class LLMClient:
    def __init__(
        self,
        base_url: str,
        model: str,
        timeout_s: float = 120.0,
        retries: int = 2,
        backoff_s: float = 0.5,
        breaker: CircuitBreaker | None = None,
        max_connections: int = 64,
        api_key: str | None = None,
    ) -> None:
        self.model = model
        self.retries = retries
        self.backoff_s = backoff_s
        self.breaker = breaker or CircuitBreaker()
        self.stats = ClientStats()
        self.http = httpx.AsyncClient(
            base_url=base_url.rstrip("/"),
            timeout=httpx.Timeout(timeout_s, connect=min(timeout_s, 5.0)),
            limits=httpx.Limits(max_connections=max_connections),
            headers=llm_auth_headers(api_key),
        )

    async def aclose(self) -> None:
        await self.http.aclose()

    async def models(self) -> list[dict[str, Any]]:
        """The served models (``id``, ``owned_by``); raises ServerUnavailable when unreachable."""
        data = await self._request("GET", "/models", None)
        if not isinstance(data.get("data"), list):
            raise ServerUnavailable("/models answered without a data list")
        return data["data"]

    async def complete(self, prompts: list[str], **params: Any) -> list[dict[str, Any]]:
        """One ``/completions`` request for all ``prompts``; the choices in prompt order."""
        # A one-element list is still a list to vLLM, but llama.cpp's server accepts only a string.
        prompt: str | list[str] = prompts[0] if len(prompts) == 1 else prompts
        data = await self._request(
            "POST", "/completions", {"model": self.model, "prompt": prompt, **params}
        )
        choices = data.get("choices")
        if not isinstance(choices, list) or len(choices) != len(prompts):
            raise ServerUnavailable(f"expected {len(prompts)} choices, got {_describe(choices)}")
        try:
            ordered = sorted(choices, key=lambda c: c["index"])
            if any(not isinstance(c["text"], str) for c in ordered):
                raise TypeError("text is not a string")
        except (KeyError, TypeError) as error:
            raise ServerUnavailable(f"malformed completion choice: {error}") from None
        return ordered

    async def chat(self, messages: list[dict[str, str]], **params: Any) -> str:
        data = await self._request(
            "POST", "/chat/completions", {"model": self.model, "messages": messages, **params}
        )
        try:
            content = data["choices"][0]["message"]["content"]
        except (KeyError, IndexError, TypeError):
            raise ServerUnavailable("malformed chat completion") from None
        if not isinstance(content, str):
            raise ServerUnavailable("chat completion content is not a string")
        return content

    async def _request(self, method: str, path: str, body: dict[str, Any] | None) -> dict:
        last_error = "no attempt made"
        for attempt in range(self.retries + 1):
            if attempt:
                await asyncio.sleep(self.backoff_s * 2 ** (attempt - 1))
            if not self.breaker.allow():
                raise ServerUnavailable(f"circuit open ({last_error})")
            self.stats.requests += 1
            try:
                response = await self.http.request(method, path, json=body)
                if 400 <= response.status_code < 500 and response.status_code not in (
                    404,
                    408,
                    429,
                ):
                    self.breaker.success()  # the server is up; this request is what is wrong
                    self.stats.rejected += 1
                    raise RequestRejected(f"HTTP {response.status_code}: {response.text[:300]}")
                if response.status_code >= 400:
                    raise ServerUnavailable(f"HTTP {response.status_code}")
                data = response.json()
                if not isinstance(data, dict):
                    raise ServerUnavailable("response body is not a JSON object")
            except (httpx.TransportError, ValueError, ServerUnavailable) as error:
                # json.JSONDecodeError is a ValueError: a truncated body is a server fault.
                self.breaker.failure()
                self.stats.failed_attempts += 1
                last_error = (
                    f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
                )
                continue
            self.breaker.success()
            return data
        raise ServerUnavailable(last_error)


def _describe(value: Any) -> str:
    return f"{len(value)}" if isinstance(value, list) else type(value).__name__
