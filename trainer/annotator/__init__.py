"""ONI's LLM annotator (paper §3.1): which captions to ask about, how to ask, how to read the
answer, and how to keep going when the server misbehaves.

    queue.py      bounded, deduplicated caption queue (LIFO or by frequency)
    pairs.py      frequency-preserving caption pairs for preference labels
    prompts.py    pinned prompt versions and chat formats
    parsing.py    strict label / preference parsing, soft labels from log-probabilities
    client.py     OpenAI-compatible HTTP client: retries, backoff, circuit breaker
    sink.py       where every answer is recorded (labels.jsonl standalone)
    annotator.py  the asyncio loop tying these together
    process.py    the annotator process beside the learner, and the learner's LabelSource
    options.py    the ``oni train`` options that configure it
"""

EMBEDDED_LLM_PORT = 8081
EMBEDDED_LLM_URL = f"http://127.0.0.1:{EMBEDDED_LLM_PORT}/v1"
EMBEDDED_LLM_MODEL = "SmolLM2-135M-Instruct"
# The LLM server's API key, where a standalone `oni train` (and the backend) read it.
LLM_API_KEY_ENV = "ONI_LLM_API_KEY"


def llm_auth_headers(api_key: str | None) -> dict[str, str] | None:
    """The headers that carry an LLM server's key (vLLM ``--api-key``, hosted OpenAI-compatible
    endpoints), or None for a server without one. httpx never logs headers."""
    return {"Authorization": f"Bearer {api_key}"} if api_key else None
