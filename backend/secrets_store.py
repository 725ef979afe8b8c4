"""The generated server secret, kept in the database so every web process and worker shares it.

The secret is the HMAC key every student's parameter seed is derived from (backend.params). It used
to be generated into a file beside a SQLite database, else ``./.vdlab-secret``: two `vdlab serve`
processes on two machines, or a `vdlab worker` elsewhere, would each generate their own and draw
different parameter sets and reference answers for the same student. The database is the one thing
they all share, so the generated secret lives there, in one row of ``server_values``.

- ``VDLAB_SECRET_KEY`` still wins (backend.config.server_secret never gets here then).
- Race-safe creation: every process proposes a value and INSERTs it only if no row exists (a
  primary-key conflict is the database's own guarantee, on SQLite and PostgreSQL alike); then all
  read the row that won. Two processes starting together end with one secret.
- Existing installs keep their seeds: the value proposed is the old secret file's content when that
  file exists, so the first start after an upgrade moves the file's secret into the database. From
  then on the file is not read again (it may be deleted; a file whose value differs from the stored
  one is reported once in the log, because seeds follow the stored value).

Anyone who can read the database can read the secret. That gives nothing new: the same reader sees
every parameter set and reference answer, which is what the secret protects.
"""

from __future__ import annotations

import logging
import secrets
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from backend.db.tables import ServerValue

log = logging.getLogger(__name__)

SECRET_NAME = "server_secret"


def _legacy_secret(path: Path) -> str | None:
    try:
        value = path.read_text().strip()
    except (FileNotFoundError, IsADirectoryError, PermissionError):
        return None
    return value or None


def _stored(db: Session, name: str) -> str | None:
    return db.scalar(select(ServerValue.value).where(ServerValue.name == name))


def stored_secret(make_session: sessionmaker[Session], legacy_file: Path | None = None) -> str:
    """The installation's generated secret: the stored one, else the legacy file's or a new one, stored."""
    with make_session() as db:
        value = _stored(db, SECRET_NAME)
    legacy = _legacy_secret(legacy_file) if legacy_file is not None else None
    if value is None:
        proposed = legacy or secrets.token_hex(32)
        try:
            with make_session() as db:
                db.add(ServerValue(name=SECRET_NAME, value=proposed))
                db.commit()
            if legacy:
                log.info("server secret moved from %s into the database (that file is no longer read)", legacy_file)
        except IntegrityError:
            pass  # another process stored its value first: that one is everyone's
        with make_session() as db:
            value = _stored(db, SECRET_NAME)
        assert value is not None, "the server secret row vanished right after it was written"
    if legacy and legacy != value:
        log.warning("%s holds a different secret from the database's; the database's is used (parameter sets "
                    "follow it). Delete that file, or set VDLAB_SECRET_KEY to the one you mean.", legacy_file)
    return value
