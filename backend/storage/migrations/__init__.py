"""Alembic migrations of the storage schema (revisions in versions/, one per schema change).
The service upgrades its database to head at start: backend.storage.migrate.upgrade_to_head."""
