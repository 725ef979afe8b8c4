"""Processes that start together on an empty database (web processes, `vdlab worker`) all migrate it.

Before the advisory lock in backend/db/migrations/env.py, two concurrent migrations of an empty
PostgreSQL database failed one of the two processes in 5 of 6 trials (UniqueViolation on
pg_type_typname_nsp_index: both created the same tables).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from sqlalchemy import create_engine, text

ROOT = Path(__file__).resolve().parents[2]
MIGRATE = "import sys; from backend.db.session import migrate; migrate(sys.argv[1])"


def test_three_processes_migrating_one_empty_database_at_once_all_succeed(empty_database_url):
    procs = [subprocess.Popen([sys.executable, "-c", MIGRATE, empty_database_url], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(3)]
    outcomes = []
    for p in procs:
        _, err = p.communicate(timeout=120)
        outcomes.append((p.returncode, err))
    assert [rc for rc, _ in outcomes] == [0, 0, 0], [err[-600:] for rc, err in outcomes if rc]
    engine = create_engine(empty_database_url)
    try:
        with engine.connect() as conn:
            versions = conn.execute(text("SELECT version_num FROM alembic_version")).scalars().all()
    finally:
        engine.dispose()
    assert len(versions) == 1  # one head, written once
