"""What tests share: fixtures (loaded as pytest plugins by tests/conftest.py) and helpers (real
servers and processes a test starts, and the flows it drives). No test module imports another."""
