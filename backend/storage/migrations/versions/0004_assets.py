"""assets, and jobs.asset_id naming the asset a job measured (issue 14, item 3).

Revision ID: 0004_assets
Revises: 0003_evaluations
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

revision = "0004_assets"
down_revision = "0003_evaluations"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "assets",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("description", sa.Text, nullable=False),
        sa.Column("created_at", sa.String(40), nullable=False),
    )
    # SQLite cannot ALTER constraints and a table rebuild of jobs would touch every row that references
    # it, but it does take ADD COLUMN with an inline REFERENCES (nullable, no default); PostgreSQL takes
    # the column and then the constraint.
    if op.get_bind().dialect.name == "sqlite":
        op.execute("ALTER TABLE jobs ADD COLUMN asset_id INTEGER REFERENCES assets (id)")
    else:
        op.add_column("jobs", sa.Column("asset_id", sa.Integer, nullable=True))
        op.create_foreign_key("fk_jobs_asset_id", "jobs", "assets", ["asset_id"], ["id"])
    op.create_index("ix_jobs_asset_id", "jobs", ["asset_id"])


def downgrade() -> None:
    op.drop_index("ix_jobs_asset_id", "jobs")
    with op.batch_alter_table("jobs") as batch:
        batch.drop_column("asset_id")
    op.drop_table("assets")
