"""Named locks held until the end of the current transaction, on every supported database.

For a check-then-write that has no row to lock (a count of rows that do not exist yet, a name nobody
has used): the transactions that take the same name run one after another.

- PostgreSQL: ``pg_advisory_xact_lock`` on a 64-bit key from the name; released at COMMIT or ROLLBACK.
- SQLite: one writer at a time is the database's own guarantee, but a deferred transaction only takes the
  write lock at its first write, so the caller must write before it reads (see
  ``backend.accounts.begin_login_attempt``); the lock here is then a no-op.
"""

from __future__ import annotations

import hashlib

from sqlalchemy import func, select
from sqlalchemy.orm import Session


def lock_key(name: str) -> int:
    """A signed 64-bit key for ``name`` (PostgreSQL's bigint), stable across processes and machines."""
    return int.from_bytes(hashlib.blake2b(name.encode(), digest_size=8).digest(), "big", signed=True)


def lock_names(db: Session, *names: str) -> None:
    """Lock each name until this transaction ends, in a fixed order (sorted keys: no deadlock between two
    callers that share some of the names)."""
    if db.get_bind().dialect.name != "postgresql":
        return
    for key in sorted({lock_key(name) for name in names}):
        db.execute(select(func.pg_advisory_xact_lock(key)))
