"""Alembic environment. Programmatic runs (backend.storage.migrate) hand in an open connection
through ``config.attributes["connection"]``; the alembic command line gives a URL with ``-x db=URL``."""

from __future__ import annotations

from alembic import context
from sqlalchemy import create_engine

from backend.storage import automation  # noqa: F401  (its tables are part of the metadata)
from backend.storage.models import Base

config = context.config
target_metadata = Base.metadata


def _run(connection) -> None:
    context.configure(connection=connection, target_metadata=target_metadata,
                      render_as_batch=connection.dialect.name == "sqlite", compare_type=True)
    with context.begin_transaction():
        context.run_migrations()


connection = config.attributes.get("connection")
if connection is not None:
    _run(connection)
else:
    url = context.get_x_argument(as_dictionary=True).get("db", "sqlite:///var/laseralign.sqlite")
    with create_engine(url).connect() as conn:
        _run(conn)
