"""a role for every bearer token (issue 14 item 5): viewer, operator or admin.

Nullable with no server default: a token made before roles existed keeps NULL and counts as
operator (what it could do then), see backend/storage/repo.py ``token_role``.

Revision ID: 0006_token_roles
Revises: 0005_automation
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

revision = "0006_token_roles"
down_revision = "0005_automation"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("tokens", sa.Column("role", sa.String(16), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("tokens") as batch:
        batch.drop_column("role")
