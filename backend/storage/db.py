"""Engine and sessions. SQLite by default (file, WAL journal, foreign keys on); PostgreSQL or
any SQLAlchemy URL by setting. The schema is made and kept current by the Alembic migrations
(backend/storage/migrate.py).

Durability: a point the API reports as measured must survive a power loss, not only a crash of
the process. SQLite in WAL mode with ``synchronous=NORMAL`` (its usual pairing) survives kill -9
but may lose the last commits on power loss: the WAL is fsynced only at checkpoints. So every
connection runs ``synchronous=FULL``: each commit fsyncs the WAL before it returns, and the API
reports a point only after its commit (issue 10, item 9). It costs about 0.3 ms per commit on
this machine's disk (a few commits per point). PostgreSQL commits durably by default
(``synchronous_commit=on``, ``fsync=on``).
"""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import create_engine, event
from sqlalchemy.engine import Engine
from sqlalchemy.orm import sessionmaker

from backend.storage.migrate import upgrade_to_head

SQLITE_SYNCHRONOUS = "FULL"  # fsync the WAL at every commit (see the module docstring)


def make_engine(url: str) -> Engine:
    if url.startswith("sqlite:///") and not url.startswith("sqlite:///:memory:"):
        Path(url[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(url, future=True)
    if engine.dialect.name == "sqlite":

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_conn, _record):  # pragma: no cover - executed by the driver
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute(f"PRAGMA synchronous={SQLITE_SYNCHRONOUS}")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.close()

    upgrade_to_head(engine)  # migrations, not create_all: existing files keep their data
    return engine


def make_sessionmaker(engine: Engine) -> sessionmaker:
    return sessionmaker(engine, expire_on_commit=False)
