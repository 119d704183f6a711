"""`oni train`'s episode-trace options (trainer/traces/recorder.py records what they say); light,
so the command line is built without gymnasium."""

from trainer.options import Option

TRACE_OPTIONS = (
    # 10: recording costs ~35 us a step (frame copies, the compressed write), a quarter of an env
    # step; one episode in 10 of one env a worker keeps that under 1% (docs/benchmarks.md).
    Option("trace_every", int, 10, "record one episode in N of each rollout worker's first env "
           "(0: none)", ge=0),
    Option("trace_keep", int, 4, "episode traces kept per rollout worker (the oldest go)",
           ge=0),
)  # fmt: skip
