"""A/B remeasurements: the pairs table (``compare A B --remeasure --history DB``).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-22
"""
import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "pairs",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("created", sa.String(length=40), nullable=False),
        sa.Column("base_ref", sa.String(length=255), nullable=False),
        sa.Column("base_commit", sa.String(length=64), nullable=True),
        sa.Column("new_ref", sa.String(length=255), nullable=False),
        sa.Column("new_commit", sa.String(length=64), nullable=True),
        sa.Column("machine_key", sa.String(length=64), nullable=False),
        sa.Column("exit_status", sa.Integer(), nullable=False),
        sa.Column("settings", sa.JSON(), nullable=False),
        sa.Column("findings", sa.JSON(), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_pairs")),
    )


def downgrade() -> None:
    op.drop_table("pairs")
