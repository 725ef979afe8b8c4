"""Creating a row that a concurrent request may create at the same moment (two tabs, a double click).

The unique key decides: the INSERT runs in a SAVEPOINT, and the loser of the race rolls back to it and
takes the row the winner stored. Safe on SQLite and on PostgreSQL under READ COMMITTED.
"""

from __future__ import annotations

from typing import Callable, TypeVar

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

T = TypeVar("T")


def create_or_winner(db: Session, create: Callable[[], T], find: Callable[[], T | None]) -> tuple[T, bool]:
    """``(create(), True)``, or ``(find(), False)`` when a concurrent transaction stored the same key
    first. ``create`` must flush; an IntegrityError that is not that race (``find`` sees nothing) is raised."""
    try:
        with db.begin_nested():
            return create(), True
    except IntegrityError:
        existing = find()
        if existing is None:
            raise
        return existing, False
