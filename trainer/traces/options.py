"""`oni train`'s episode-trace options (trainer/traces/recorder.py records what they say); light,
so the command line is built without gymnasium."""

from trainer.options import Option

TRACE_OPTIONS = (
    Option("trace_every", int, 1, "record one episode in N of each rollout worker's first env "
           "(0: none)"),
    Option("trace_keep", int, 4, "episode traces kept per rollout worker (the oldest go)"),
)  # fmt: skip
