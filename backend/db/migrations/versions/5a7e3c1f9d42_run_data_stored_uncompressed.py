"""runs.data stored as it comes on PostgreSQL (STORAGE EXTERNAL): the arrays are zstd-compressed already

PostgreSQL tries pglz on every value over ~2 kB before it moves it out of line (TOAST). A run's arrays
are zstd output, which pglz cannot shrink, so the attempt was pure cost: 1.4 ms of the 2.8 ms that
storing a clutch run's outcome took (benchmarks/bench_queue.py's stage trace, a 72 kB blob). EXTERNAL
keeps the out-of-line storage and skips the compression. SQLite has no such setting: nothing to do.

Revision ID: 5a7e3c1f9d42
Revises: b4d81f0c6e2a
Create Date: 2026-12-22 05:40:00
"""
from alembic import op


revision = '5a7e3c1f9d42'
down_revision = 'b4d81f0c6e2a'
branch_labels = None
depends_on = None


def upgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute("ALTER TABLE runs ALTER COLUMN data SET STORAGE EXTERNAL")


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute("ALTER TABLE runs ALTER COLUMN data SET STORAGE EXTENDED")
