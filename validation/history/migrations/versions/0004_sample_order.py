"""The timing samples in the order every reader takes them: an index on (render_id, i).

The dashboard reads every sample of the history ordered by render and frame, and load_run those of
one run's renders in frame order: with the index both walk it instead of sorting the table (at
5,000 runs x 40 scenes, tens of millions of rows).

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-22
"""
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_index(op.f("ix_timing_samples_render_id_i"), "timing_samples", ["render_id", "i"], unique=False)


def downgrade() -> None:
    op.drop_index(op.f("ix_timing_samples_render_id_i"), table_name="timing_samples")
