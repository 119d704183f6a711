"""What the LLM server a run names can do now: asked at launch and by ``/api/health``.

Busy is not down. llama.cpp answers ``/v1/models`` only between its completions, so while a run
annotates the question can wait behind a queue: a timeout says "busy" and a launch goes ahead
(its annotator waits its turn), while a refused connection or an error answer says "down". A
launch naming a server that is down is refused (a typo in its URL, most likely), except the
backend's own server, which may still be loading its model: its runs wait for it. A model the
server does not serve is always refused.
"""

from dataclasses import dataclass, field
from typing import Literal

import httpx

from backend.services.errors import FieldError

LLMState = Literal["ok", "busy", "down"]


@dataclass(frozen=True)
class LLMServerState:
    state: LLMState
    models: list[str] = field(default_factory=list)
    detail: str = ""


def probe(url: str, timeout_s: float) -> LLMServerState:
    """One ``GET {url}/models`` under ``timeout_s``."""
    try:
        response = httpx.get(f"{url.rstrip('/')}/models", timeout=timeout_s)
    except httpx.TimeoutException:
        return LLMServerState("busy", detail=f"no answer to /models within {timeout_s:g} s")
    except (httpx.HTTPError, httpx.InvalidURL) as err:
        return LLMServerState("down", detail=str(err) or type(err).__name__)
    if response.status_code != 200:
        return LLMServerState("down", detail=f"/models answered HTTP {response.status_code}")
    try:
        models = [str(m["id"]) for m in response.json()["data"]]
    except (ValueError, KeyError, TypeError):
        return LLMServerState("down", detail="/models answered without a list of models")
    return LLMServerState("ok", models)


def check_serves(url: str, model: str, timeout_s: float, refuse_down: bool) -> LLMServerState:
    """The server's state; FieldError (422) when it does not serve ``model`` (``llm_model``,
    with the models it does serve) or, with ``refuse_down``, when it is down (``llm_url``)."""
    state = probe(url, timeout_s)
    if state.state == "down" and refuse_down:
        raise FieldError("llm_url", f"the LLM server at {url} does not answer: {state.detail}")
    if state.state == "ok" and model not in state.models:
        offered = ", ".join(repr(m) for m in state.models) or "no model"
        raise FieldError("llm_model", f"{url} serves {offered}, not {model!r}")
    return state
