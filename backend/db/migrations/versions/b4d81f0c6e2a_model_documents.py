"""model_documents: saved model documents per student and assignment, the teacher's starting and reference models (issue 23)

Revision ID: b4d81f0c6e2a
Revises: 7d4e2c9b8a31
Create Date: 2026-12-22 02:10:00
"""
from alembic import op
import sqlalchemy as sa
import backend.db.tables


revision = 'b4d81f0c6e2a'
down_revision = '7d4e2c9b8a31'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table('model_documents',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('assignment_id', sa.Integer(), nullable=False),
    sa.Column('slot', sa.String(length=32), nullable=False),
    sa.Column('student_id', sa.Integer(), nullable=True),
    sa.Column('document', sa.JSON(), nullable=False),
    sa.Column('updated_by', sa.Integer(), nullable=True),
    sa.Column('updated_at', backend.db.tables.UTCDateTime(), nullable=False),
    sa.ForeignKeyConstraint(['assignment_id'], ['assignments.id'], ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['student_id'], ['users.id'], ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['updated_by'], ['users.id'], ondelete='SET NULL'),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('assignment_id', 'slot')
    )
    op.create_index(op.f('ix_model_documents_assignment_id'), 'model_documents', ['assignment_id'], unique=False)


def downgrade() -> None:
    op.drop_index(op.f('ix_model_documents_assignment_id'), table_name='model_documents')
    op.drop_table('model_documents')
