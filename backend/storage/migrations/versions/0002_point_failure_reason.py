"""points.failure_reason: why a failed point failed (commit 93b8a67, issue 10).

Revision ID: 0002_point_failure_reason
Revises: 0001_baseline
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

revision = "0002_point_failure_reason"
down_revision = "0001_baseline"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("points", sa.Column("failure_reason", sa.Text, nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("points") as batch:
        batch.drop_column("failure_reason")
