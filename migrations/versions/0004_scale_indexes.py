"""scale: indexes the hot paths need, proposal flags outside the payload

Revision ID: 0004_scale_indexes
Revises: 0002_models
Create Date: 2026-12-16 18:00:00

- ``ix_labels_status_lane_frame`` (status, lane, frame_id) replaces ``ix_labels_status``: the
  human and done labels (queue counts, progress, the dashboard, the default export, the
  sampler's exclusions) are found without reading the proposed ones, index-only;
- ``ix_revisions_user_created`` (user_id, created_at): a person's changes (throughput)
  without reading the machine's ``propose`` revisions;
- ``proposals.flags``: a copy of ``payload["flags"]`` (filled here for existing rows), so the
  sampler and the queue read a proposal's difficulty signals without parsing its mask.
"""
import sqlalchemy as sa
from alembic import op

revision = "0004_scale_indexes"
down_revision = "0003_flags_gold"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("proposals", schema=None) as batch_op:
        batch_op.add_column(sa.Column("flags", sa.JSON(), nullable=True))
    if op.get_bind().dialect.name == "postgresql":
        op.execute("UPDATE proposals SET flags = payload -> 'flags'")
    else:
        op.execute("UPDATE proposals SET flags = json_extract(payload, '$.flags')")
    with op.batch_alter_table("labels", schema=None) as batch_op:
        batch_op.drop_index("ix_labels_status")
        batch_op.create_index("ix_labels_status_lane_frame", ["status", "lane", "frame_id"], unique=False)
    with op.batch_alter_table("revisions", schema=None) as batch_op:
        batch_op.create_index("ix_revisions_user_created", ["user_id", "created_at"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("revisions", schema=None) as batch_op:
        batch_op.drop_index("ix_revisions_user_created")
    with op.batch_alter_table("labels", schema=None) as batch_op:
        batch_op.drop_index("ix_labels_status_lane_frame")
        batch_op.create_index("ix_labels_status", ["status"], unique=False)
    with op.batch_alter_table("proposals", schema=None) as batch_op:
        batch_op.drop_column("flags")
