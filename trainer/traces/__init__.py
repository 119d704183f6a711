"""Episode traces: the recorder (rollout workers), their files, and `oni eval`."""
