"""Storage on PostgreSQL by URL: a throwaway server (Debian's postgresql, started here on a unix
socket in a temporary folder, no TCP) and the same repository operations as on SQLite."""

import glob
import os
import pwd
import shutil
import subprocess
import tempfile

import pytest

from api_schema.jobs import JobCreate, RectangularGrid
from backend.storage.db import make_engine, make_sessionmaker
from backend.storage.repo import Repo


def _bin(name):
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    if not found:
        pytest.fail("PostgreSQL is not installed: `make test` installs Debian's postgresql (make db-deps)")
    return found[-1]


@pytest.fixture(scope="module")
def pg_url():
    user = "postgres"
    pwd.getpwnam(user)
    d = tempfile.mkdtemp(prefix="laseralign-pg-")
    shutil.chown(d, user)
    data = os.path.join(d, "data")

    def as_pg(*cmd):
        return subprocess.run(["su", user, "-s", "/bin/sh", "-c", " ".join(cmd)], capture_output=True, text=True,
                              timeout=120)

    r = as_pg(_bin("initdb"), "-D", data, "-A", "trust", "-U", user)
    assert r.returncode == 0, r.stderr
    r = as_pg(_bin("pg_ctl"), "-D", data, "-w", "-l", os.path.join(d, "log"), "-o",
              f"\"-c listen_addresses='' -k {d} -p 55432\"", "start")
    assert r.returncode == 0, r.stderr
    try:
        yield f"postgresql+psycopg://{user}@/postgres?host={d}&port=55432"
    finally:
        as_pg(_bin("pg_ctl"), "-D", data, "-m", "immediate", "stop")
        shutil.rmtree(d, ignore_errors=True)


def test_jobs_points_and_readings_round_trip_on_postgres(pg_url):
    engine = make_engine(pg_url)
    assert engine.dialect.name == "postgresql"
    repo = Repo(make_sessionmaker(engine))
    grid = RectangularGrid(rows=1, columns=2, spacing_x_mm=1000, spacing_y_mm=1000)
    spec = JobCreate(kind="flatness_grid", grid=grid)
    job_id = repo.create_job(spec)
    repo.record_point(job_id, 1, state="measured", readings=[(0.0, 0.01, -0.2), (0.01, 0.0, -0.21)],
                      documents=[("event", {"n": 2})], attempts=1, height_mm=0.205)
    repo.record_point(job_id, 1, state="measured", readings=[(0.0, 0.01, -0.2)], documents=[], attempts=2,
                      height_mm=0.2)  # a re-measure replaces, never duplicates
    pts = repo.points(job_id)
    assert [p.state for p in pts] == ["pending", "measured"]
    assert pts[1].height_mm == 0.2 and pts[1].attempts == 2
    assert len(repo.readings(job_id)) == 1
    token = repo.create_token("pg")
    assert repo.token_valid(token) and not repo.token_valid("nope")
    engine.dispose()


def test_migrations_reach_head_on_postgres_with_the_asset_foreign_key(pg_url):
    from sqlalchemy import inspect

    from backend.storage.migrate import current_revision, head_revision
    from backend.storage.workbench import Workbench

    engine = make_engine(pg_url)  # the schema the first test made, upgraded again: idempotent
    assert current_revision(engine) == head_revision()
    fks = inspect(engine).get_foreign_keys("jobs")
    assert any(fk["referred_table"] == "assets" and fk["constrained_columns"] == ["asset_id"] for fk in fks)
    wb = Workbench(make_sessionmaker(engine))
    asset_id = wb.create_asset("plate", "")
    job_id = Repo(make_sessionmaker(engine)).create_job(JobCreate(kind="measure", point={"x_mm": 1, "y_mm": 2},
                                                                  asset_id=asset_id))
    assert wb.asset_job_ids(asset_id) == [job_id]
    assert wb.add_evaluation(job_id, {}, {"flatness_mm": 1.0})["job_id"] == job_id
    engine.dispose()
