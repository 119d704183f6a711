"""Benchmarks: each module a script (`python bench/<name>.py`) that prints a table; their
numbers are in docs/benchmarks.md."""
