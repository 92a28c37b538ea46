"""evaluations: re-evaluations of a job from its stored readings (issue 14, item 2).

Revision ID: 0003_evaluations
Revises: 0002_point_failure_reason
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

revision = "0003_evaluations"
down_revision = "0002_point_failure_reason"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "evaluations",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("job_id", sa.Integer, sa.ForeignKey("jobs.id"), nullable=False),
        sa.Column("created_at", sa.String(40), nullable=False),
        sa.Column("request_json", sa.Text, nullable=False),
        sa.Column("result_json", sa.Text, nullable=False),
    )
    op.create_index("ix_evaluations_job_id", "evaluations", ["job_id"])


def downgrade() -> None:
    op.drop_table("evaluations")
