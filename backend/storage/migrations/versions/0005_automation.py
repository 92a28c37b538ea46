"""Automation tables of issue 15 (idempotency keys, webhooks, their delivery log), merged to main
while this revision chain was being written; a database that main's create_all made already has
them, so each table is created only when it is missing.

Revision ID: 0005_automation
Revises: 0004_assets
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

revision = "0005_automation"
down_revision = "0004_assets"
branch_labels = None
depends_on = None


def upgrade() -> None:
    have = set(sa.inspect(op.get_bind()).get_table_names())
    if "idempotency_keys" not in have:
        op.create_table(
            "idempotency_keys",
            sa.Column("id", sa.Integer, primary_key=True),
            sa.Column("scope", sa.String(200), nullable=False),
            sa.Column("key", sa.String(255), nullable=False),
            sa.Column("body_sha256", sa.String(64), nullable=False),
            sa.Column("status_code", sa.Integer, nullable=False),
            sa.Column("response_json", sa.Text, nullable=False),
            sa.Column("created_at", sa.String(40), nullable=False),
            sa.UniqueConstraint("scope", "key", name="uq_idempotency"),
        )
        op.create_index("ix_idempotency_keys_created_at", "idempotency_keys", ["created_at"])
    if "webhooks" not in have:
        op.create_table(
            "webhooks",
            sa.Column("id", sa.Integer, primary_key=True),
            sa.Column("url", sa.Text, nullable=False),
            sa.Column("events_json", sa.Text, nullable=False),
            sa.Column("secret", sa.Text, nullable=False),
            sa.Column("created_at", sa.String(40), nullable=False),
            sa.Column("active", sa.Boolean, nullable=False),
        )
    if "webhook_deliveries" not in have:
        op.create_table(
            "webhook_deliveries",
            sa.Column("id", sa.Integer, primary_key=True),
            sa.Column("webhook_id", sa.Integer, sa.ForeignKey("webhooks.id", ondelete="CASCADE"), nullable=False),
            sa.Column("delivery_id", sa.String(64), nullable=False),
            sa.Column("event", sa.String(64), nullable=False),
            sa.Column("attempt", sa.Integer, nullable=False),
            sa.Column("at", sa.String(40), nullable=False),
            sa.Column("status_code", sa.Integer, nullable=True),
            sa.Column("ok", sa.Boolean, nullable=False),
            sa.Column("error", sa.Text, nullable=True),
            sa.Column("duration_s", sa.Float, nullable=True),
            sa.Column("next_retry_s", sa.Float, nullable=True),
        )
        op.create_index("ix_webhook_deliveries_webhook_id", "webhook_deliveries", ["webhook_id"])
        op.create_index("ix_webhook_deliveries_delivery_id", "webhook_deliveries", ["delivery_id"])


def downgrade() -> None:
    for name in ("webhook_deliveries", "webhooks", "idempotency_keys"):
        op.drop_table(name)
