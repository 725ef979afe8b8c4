"""assignment feedback and scoring policies

assignments.feedback (correct | direction | distance) and assignments.scoring
(best_attempt | best_per_task); existing assignments get the new defaults.

Revision ID: 6c80a1a8f02b
Revises: dc5008ae5247
Create Date: 2026-12-16 05:13:46.328870
"""
from alembic import op
import sqlalchemy as sa
import backend.db.tables


revision = '6c80a1a8f02b'
down_revision = 'dc5008ae5247'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('assignments', schema=None) as batch_op:
        batch_op.add_column(sa.Column('feedback', sa.String(length=16), server_default='direction', nullable=False))
        batch_op.add_column(sa.Column('scoring', sa.String(length=16), server_default='best_per_task', nullable=False))


def downgrade() -> None:
    with op.batch_alter_table('assignments', schema=None) as batch_op:
        batch_op.drop_column('scoring')
        batch_op.drop_column('feedback')
