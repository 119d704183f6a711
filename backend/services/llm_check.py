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

from backend.schemas.runs import LLMMode
from backend.services.errors import FieldError
from backend.settings import Settings, llm_key
from trainer.annotator import llm_auth_headers
from trainer.methods import METHOD_SPECS

# How long a read that must answer fast (/api/health, /api/defaults) waits for /models.
QUICK_PROBE_S = 2.0
LLMState = Literal["ok", "busy", "down"]
# /v1/models' owned_by, by server: vLLM says "vllm"; llama-cpp-python (the embedded server) "me",
# llama.cpp's own server "llamacpp".
ENGINES = {"vllm": "vllm", "me": "llama.cpp", "llamacpp": "llama.cpp"}
# Why each server gets its default annotation mode (the launch form shows it beside the field).
MODE_FOR_ENGINE: dict[str | None, tuple[LLMMode, str]] = {
    "vllm": ("generate", "vLLM: the paper's generate mode (reasoning, then the label)"),
    "llama.cpp": ("score", "llama.cpp on a CPU: score mode reads the label's log-probabilities in "
                  "one token; generate mode writes up to 4096 tokens a caption and falls behind"),
    None: ("generate", "the paper's generate mode (reasoning, then the label)"),
}  # fmt: skip


@dataclass(frozen=True)
class LLMServerState:
    state: LLMState
    models: list[str] = field(default_factory=list)
    detail: str = ""
    engine: str | None = None  # "vllm" or "llama.cpp" when /models said so


PAIRS_NEED_GENERATE = "pairs (ranking) need generate mode: score mode rates one caption"


def probe_own_server(settings: Settings) -> LLMServerState | None:
    """The backend's own LLM server asked for a read that must answer fast (/api/health,
    /api/defaults): with its key, waiting at most QUICK_PROBE_S; None without a server."""
    if not settings.llm_url:
        return None
    timeout = min(settings.llm_probe_timeout_s, QUICK_PROBE_S)
    return probe(settings.llm_url, timeout, llm_key(settings))


def default_mode(engine: str | None, method: str | None = None) -> tuple[LLMMode, str]:
    """The annotation mode a run of ``method`` on this server gets unless it names one, and why:
    a method whose labels allow one mode only gets it (ranking generates: score mode reads one
    label's log-probabilities, not a preference; METHOD_SPECS, trainer/methods.py)."""
    if method in METHOD_SPECS and "score" not in METHOD_SPECS[method].llm_modes:
        return "generate", PAIRS_NEED_GENERATE
    return MODE_FOR_ENGINE.get(engine, MODE_FOR_ENGINE[None])


def probe(url: str, timeout_s: float, api_key: str | None = None) -> LLMServerState:
    """One ``GET {url}/models`` under ``timeout_s``."""
    headers = llm_auth_headers(api_key)
    try:
        response = httpx.get(f"{url.rstrip('/')}/models", timeout=timeout_s, headers=headers)
    except httpx.TimeoutException:
        return LLMServerState("busy", detail=f"no answer to /models within {timeout_s:g} s")
    except (httpx.HTTPError, httpx.InvalidURL) as err:
        return LLMServerState("down", detail=str(err) or type(err).__name__)
    if response.status_code == 401:
        return LLMServerState("down", detail="/models answered 401: it needs an API key "
                              "(ONI_LLM_API_KEY), or another one")  # fmt: skip
    if response.status_code != 200:
        return LLMServerState("down", detail=f"/models answered HTTP {response.status_code}")
    try:
        data = response.json()["data"]
        models = [str(m["id"]) for m in data]
    except (ValueError, KeyError, TypeError):
        return LLMServerState("down", detail="/models answered without a list of models")
    owners = {m.get("owned_by") for m in data if isinstance(m.get("owned_by"), str)}
    engine = next((ENGINES[o] for o in sorted(owners) if o in ENGINES), None)
    return LLMServerState("ok", models, engine=engine)


def check_serves(
    url: str, model: str, timeout_s: float, refuse_down: bool, api_key: str | None = None
) -> LLMServerState:
    """The server's state; FieldError (422) when it does not serve ``model`` (``llm_model``,
    with the models it does serve) or, with ``refuse_down``, when it is down (``llm_url``)."""
    state = probe(url, timeout_s, api_key)
    if state.state == "down" and refuse_down:
        raise FieldError("llm_url", f"the LLM server at {url} does not answer: {state.detail}")
    if state.state == "ok" and model not in state.models:
        offered = ", ".join(repr(m) for m in state.models) or "no model"
        raise FieldError("llm_model", f"{url} serves {offered}, not {model!r}")
    return state
