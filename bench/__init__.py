"""Benchmarks: each module a script (`python bench/<name>.py`) that prints a table; docs/benchmarks.md."""
