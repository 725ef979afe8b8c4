"""Passwords (Argon2id via pwdlib), login tokens and CSRF secrets.

Tokens are random 256-bit strings handed to the client once; the database keeps only their
SHA-256, so a copy of the database cannot be used to log in.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from datetime import datetime, timedelta, timezone

from pwdlib import PasswordHash
from sqlalchemy import bindparam, select
from sqlalchemy.orm import Session, joinedload

from backend.db.tables import Token, User

_hasher = PasswordHash.recommended()  # Argon2id
# Verifying against this when the user does not exist keeps the timing of a bad username and a
# bad password alike.
_DUMMY_HASH = _hasher.hash("vdlab-dummy-password-for-timing")


def hash_password(password: str) -> str:
    return _hasher.hash(password)


UNUSABLE_PREFIX = "!"  # never the start of a hash pwdlib writes (those start with "$")


def unusable_password_hash() -> str:
    """A stored password hash that no password matches, for an account that signs in elsewhere (an LMS's
    user): no Argon2 to compute (~0.4 s), so making such accounts costs nothing inside a transaction."""
    return UNUSABLE_PREFIX + secrets.token_urlsafe(16)


def verify_password(password: str, password_hash: str | None) -> bool:
    if password_hash is None or password_hash.startswith(UNUSABLE_PREFIX):
        _hasher.verify(password, _DUMMY_HASH)  # the same time as a real check: no oracle of the account kind
        return False
    return _hasher.verify(password, password_hash)


def new_password() -> str:
    """A one-time password a person can type: 4 groups of 4 letters and digits."""
    alphabet = "abcdefghjkmnpqrstuvwxyz23456789"
    return "-".join("".join(secrets.choice(alphabet) for _ in range(4)) for _ in range(4))


def sha256(value: str) -> str:
    return hashlib.sha256(value.encode()).hexdigest()


def issue_token(db: Session, user: User, kind: str, ttl_hours: float) -> tuple[str, str | None, Token]:
    """Create a login. Returns (token, csrf secret or None, row); only hashes are stored."""
    token = secrets.token_urlsafe(32)
    csrf = secrets.token_urlsafe(24) if kind == "cookie" else None
    row = Token(
        user_id=user.id,
        token_hash=sha256(token),
        kind=kind,
        csrf_hash=sha256(csrf) if csrf else None,
        expires_at=datetime.now(timezone.utc) + timedelta(hours=ttl_hours),
    )
    db.add(row)
    db.flush()
    return token, csrf, row


# Built once (every signed-in request runs it), the user in the same query: a lazy load of
# ``Token.user`` was a second query, and building the statement per request cost more than running it.
_LOGIN_BY_HASH = select(Token).options(joinedload(Token.user, innerjoin=True)).where(
    Token.token_hash == bindparam("token_hash"))


def lookup_token(db: Session, token: str) -> Token | None:
    """The live login for this token (its ``user`` loaded), or None when unknown, expired or revoked."""
    row = db.scalar(_LOGIN_BY_HASH, {"token_hash": sha256(token)})
    if row is None or row.revoked_at is not None or row.expires_at <= datetime.now(timezone.utc):
        return None
    return row


def csrf_matches(row: Token, csrf: str | None) -> bool:
    return bool(csrf and row.csrf_hash and hmac.compare_digest(row.csrf_hash, sha256(csrf)))


def derive_seed(secret: str, assignment_id: int, student_id: int, roll: int) -> str:
    """The per-student seed: HMAC-SHA256(server secret, assignment, student, roll), hex."""
    msg = f"{assignment_id}:{student_id}:{roll}".encode()
    return hmac.new(secret.encode(), msg, hashlib.sha256).hexdigest()
