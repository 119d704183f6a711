"""Test doubles: stand-ins for outside services that can be told to misbehave."""
