"""Intrinsic reward methods, each in its own file next to its equation."""
