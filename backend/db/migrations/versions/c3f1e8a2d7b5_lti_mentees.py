"""lti_mentees: the students an observer (LMS Mentor) mentors, from the launch's role_scope_mentor claim (issue 21)

Revision ID: c3f1e8a2d7b5
Revises: 5a7e3c1f9d42
Create Date: 2026-12-22 05:45:00
"""
from alembic import op
import sqlalchemy as sa


revision = 'c3f1e8a2d7b5'
down_revision = '5a7e3c1f9d42'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table('lti_mentees',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('course_id', sa.Integer(), nullable=False),
    sa.Column('observer_id', sa.Integer(), nullable=False),
    sa.Column('platform_id', sa.Integer(), nullable=False),
    sa.Column('mentee_sub', sa.String(length=255), nullable=False),
    sa.ForeignKeyConstraint(['course_id'], ['courses.id'], ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['observer_id'], ['users.id'], ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['platform_id'], ['lti_platforms.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('course_id', 'observer_id', 'platform_id', 'mentee_sub')
    )
    with op.batch_alter_table('lti_mentees', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_lti_mentees_course_id'), ['course_id'], unique=False)
        batch_op.create_index(batch_op.f('ix_lti_mentees_observer_id'), ['observer_id'], unique=False)


def downgrade() -> None:
    with op.batch_alter_table('lti_mentees', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_lti_mentees_observer_id'))
        batch_op.drop_index(batch_op.f('ix_lti_mentees_course_id'))
    op.drop_table('lti_mentees')
