"""API tokens: random secrets shown once, stored only as sha256 digests.

A digest (not a slow password hash) is right here: the secrets are 256-bit random, so there is
nothing to brute-force, and every request must verify one quickly.
"""

import hashlib
import secrets

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import ROLES, Token, utcnow

TOKEN_PREFIX = "oni_"


def hash_token(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def create_token(
    session: Session, name: str, role: str, run_id: int | None = None
) -> tuple[Token, str]:
    """Add a token to the session and return it with its secret (the only time it exists).

    Role ``run`` needs ``run_id`` (the one run it may report into); other roles must not have one.
    """
    if role not in ROLES:
        raise ValueError(f"role must be one of {list(ROLES)}, not {role!r}")
    if (role == "run") != (run_id is not None):
        raise ValueError("a run token needs run_id, and only a run token has one")
    secret = TOKEN_PREFIX + secrets.token_urlsafe(32)
    token = Token(name=name, role=role, token_hash=hash_token(secret), run_id=run_id)
    session.add(token)
    return token, secret


def find_token(session: Session, secret: str) -> Token | None:
    token = session.scalar(select(Token).where(Token.token_hash == hash_token(secret)))
    if token is None or token.revoked_at is not None:
        return None
    return token


def list_tokens(session: Session, include_run_tokens: bool = False) -> list[Token]:
    """Newest first; the runs' own tokens (one per run start) only when asked for."""
    stmt = select(Token).order_by(Token.id.desc())
    if not include_run_tokens:
        stmt = stmt.where(Token.role != "run")
    return list(session.scalars(stmt))


def revoke_token(session: Session, token: Token) -> None:
    """From the next request on the secret is refused (find_token); the row stays, for audits.
    Revoking twice keeps the first time."""
    if token.revoked_at is None:
        token.revoked_at = utcnow()
