"""server_values: the generated server secret in the database, shared by every process (issue 12.3)

Revision ID: 7d4e2c9b8a31
Revises: 3f9c1a7d2b10
Create Date: 2026-12-21 18:00:00
"""
from alembic import op
import sqlalchemy as sa
import backend.db.tables


revision = '7d4e2c9b8a31'
down_revision = '3f9c1a7d2b10'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table('server_values',
    sa.Column('name', sa.String(length=64), nullable=False),
    sa.Column('value', sa.Text(), nullable=False),
    sa.Column('created_at', backend.db.tables.UTCDateTime(), nullable=False),
    sa.PrimaryKeyConstraint('name')
    )


def downgrade() -> None:
    op.drop_table('server_values')
