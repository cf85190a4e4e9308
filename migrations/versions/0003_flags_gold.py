"""flags_gold: gold frames (the reference labels residents are scored against); the difficult and
occluded flags live in the labels' JSON flags and need no column

Revision ID: 0003_flags_gold
Revises: 0002_models
"""
import sqlalchemy as sa
from alembic import op

revision = '0003_flags_gold'
down_revision = '0002_models'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table('gold_frames',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('frame_id', sa.Integer(), nullable=False),
    sa.Column('added_by', sa.String(length=64), nullable=True),
    sa.Column('source', sa.String(length=16), nullable=False),
    sa.Column('created_at', sa.DateTime(), nullable=False),
    sa.ForeignKeyConstraint(['frame_id'], ['frames.id'], ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('frame_id')
    )


def downgrade() -> None:
    op.drop_table('gold_frames')
