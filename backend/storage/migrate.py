"""Schema migrations, run programmatically: ``upgrade_to_head(engine)`` brings any database this
project ever wrote (SQLite file or PostgreSQL URL) to the schema of backend/storage/models.py.

A database from before migrations (release 0.1, commit b41962d, made with ``create_all``) has no
``alembic_version`` table: it is stamped with the revision its tables match, then upgraded. An empty
database is built by running every revision from the baseline, so the migrations themselves are what
make every new database (a test compares the result with the models)."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import inspect
from sqlalchemy.engine import Connection, Engine

MIGRATIONS = Path(__file__).resolve().parent / "migrations"
BASELINE = "0001_baseline"


def alembic_config(connection: Connection | None = None) -> Config:
    cfg = Config(str(MIGRATIONS / "alembic.ini"))
    cfg.set_main_option("script_location", str(MIGRATIONS))
    if connection is not None:
        cfg.attributes["connection"] = connection
    return cfg


def head_revision() -> str:
    return ScriptDirectory.from_config(alembic_config()).get_current_head()


def current_revision(engine: Engine) -> str | None:
    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def _legacy_revision(conn: Connection) -> str | None:
    """The revision an unversioned database's tables match (None: an empty database)."""
    insp = inspect(conn)
    if not insp.has_table("jobs"):
        return None
    points = {c["name"] for c in insp.get_columns("points")} if insp.has_table("points") else set()
    return "0002_point_failure_reason" if "failure_reason" in points else BASELINE


def upgrade_to_head(engine: Engine) -> str:
    """Upgrade (or create) the database to the newest revision; returns it. Idempotent."""
    with engine.begin() as conn:
        cfg = alembic_config(conn)
        if MigrationContext.configure(conn).get_current_revision() is None:
            legacy = _legacy_revision(conn)
            if legacy is not None:
                command.stamp(cfg, legacy)
        command.upgrade(cfg, "head")
    return head_revision()
