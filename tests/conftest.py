"""The fixtures every test may use, from tests/support/: databases and API clients, tokens and
run rows, the embedded LLM server, the single-node Slurm cluster."""

pytest_plugins = [
    "tests.support.databases",
    "tests.support.api",
    "tests.support.llm",
    "tests.support.slurm_cluster",
]
