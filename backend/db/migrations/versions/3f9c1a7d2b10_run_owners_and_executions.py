"""Run owners and executions: runs.runner, runs.executions, service_instances (issue 12)

A run is owned by the executor that runs it ("queue", or the id of the service instance whose
embedded pool runs it); live instances beat in service_instances, so a process starting up fails only
the runs of instances that stopped beating. runs.executions counts worker starts of a run.

Revision ID: 3f9c1a7d2b10
Revises: 8e2ac882e006
Create Date: 2026-12-21 17:30:00
"""
from alembic import op
import sqlalchemy as sa
import backend.db.tables


revision = '3f9c1a7d2b10'
down_revision = '8e2ac882e006'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table('service_instances',
    sa.Column('id', sa.String(length=64), nullable=False),
    sa.Column('host', sa.String(length=255), nullable=False),
    sa.Column('pid', sa.Integer(), nullable=False),
    sa.Column('started_at', backend.db.tables.UTCDateTime(), nullable=False),
    sa.Column('heartbeat_at', backend.db.tables.UTCDateTime(), nullable=False),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('service_instances', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_service_instances_heartbeat_at'), ['heartbeat_at'], unique=False)

    with op.batch_alter_table('runs', schema=None) as batch_op:
        batch_op.add_column(sa.Column('runner', sa.String(length=64), nullable=True))
        batch_op.add_column(sa.Column('executions', sa.Integer(), server_default='0', nullable=False))
        batch_op.create_index(batch_op.f('ix_runs_runner'), ['runner'], unique=False)


def downgrade() -> None:
    with op.batch_alter_table('runs', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_runs_runner'))
        batch_op.drop_column('executions')
        batch_op.drop_column('runner')

    with op.batch_alter_table('service_instances', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_service_instances_heartbeat_at'))

    op.drop_table('service_instances')
