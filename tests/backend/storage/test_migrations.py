"""Migrations: a database file written by release 0.1 (commit b41962d, tests/fixtures/, made by
make_release_0_1_db.py with that code's own service) opens after the upgrade with every job, point,
reading, document, result and token intact; a new database built by the revisions equals the models."""

import json
import shutil
import time
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, inspect, text

from backend.app import create_app
from backend.settings import Settings
from backend.storage.db import make_engine
from backend.storage.migrate import current_revision, head_revision, upgrade_to_head
from backend.storage.models import Base

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"
OLD_DB = FIXTURES / "laseralign-b41962d.sqlite"
EXPECT = json.loads((FIXTURES / "laseralign-b41962d.json").read_text())


@pytest.fixture
def old_db(tmp_path):
    db = tmp_path / "old.sqlite"
    shutil.copy(OLD_DB, db)
    return db


def test_the_fixture_is_an_unversioned_release_0_1_database(old_db):
    eng = create_engine(f"sqlite:///{old_db}")
    insp = inspect(eng)
    assert not insp.has_table("alembic_version")
    assert "failure_reason" not in {c["name"] for c in insp.get_columns("points")}
    eng.dispose()


def test_upgrade_stamps_the_baseline_and_reaches_head(old_db):
    eng = make_engine(f"sqlite:///{old_db}")
    assert current_revision(eng) == head_revision()
    cols = {c["name"] for c in inspect(eng).get_columns("points")}
    assert "failure_reason" in cols
    assert upgrade_to_head(eng) == head_revision()  # idempotent
    eng.dispose()


def test_old_database_keeps_every_job_point_reading_result_and_token(old_db):
    settings = Settings(db_url=f"sqlite:///{old_db}", sim_realtime=False)
    with TestClient(create_app(settings)) as c:
        repo = c.app.state.service.repo
        for job_id, want in EXPECT["jobs"].items():
            job = c.get(f"/api/v1/jobs/{job_id}").json()
            assert job["state"] == want["state"] and job["kind"] == want["kind"]
            assert job["result"] == want["result"]
            points = c.get(f"/api/v1/jobs/{job_id}/points").json()
            assert [{k: v for k, v in p.items() if k != "failure_reason"} for p in points] == want["points"]
            assert all(p["failure_reason"] is None for p in points)
            assert len(repo.readings(int(job_id))) == want["n_readings"] > 0 or want["state"] != "completed"
            assert len(repo.documents(int(job_id))) == want["n_documents"]
            if want["results"] is not None:
                got = c.get(f"/api/v1/jobs/{job_id}/results").json()
                for ref, r in want["results"]["references"].items():
                    assert got["references"][ref]["flatness_mm"] == pytest.approx(r["flatness_mm"], abs=1e-12)
        labels = [p["label"] for p in c.get("/api/v1/jobs/2/points").json()]
        assert labels == ["bolt A", "bolt B", "corner"]
        # the old tokens still authenticate writes
        for plain in EXPECT["token_plain"].values():
            assert repo.token_valid(plain)
        r = c.post("/api/v1/jobs/3/cancel", headers={"Authorization": f"Bearer {EXPECT['token_plain']['ci']}"})
        assert r.status_code == 200
        for _ in range(600):
            if c.get("/api/v1/jobs/3").json()["state"] == "cancelled":
                break
            time.sleep(0.05)
        assert c.get("/api/v1/jobs/3").json()["state"] == "cancelled"
        # and the upgraded file takes new work: a job created after the upgrade gets the next id
        r = c.post("/api/v1/jobs", json={"kind": "measure", "point": {"x_mm": 1000, "y_mm": 0}},
                   headers={"Authorization": f"Bearer {EXPECT['token_plain']['tablet']}"})
        assert r.status_code == 201 and r.json()["id"] == 4
    eng = create_engine(f"sqlite:///{old_db}")
    with eng.connect() as conn:
        digests = set(conn.execute(text("SELECT token_sha256 FROM tokens")).scalars())
    assert digests == set(EXPECT["tokens"].values())
    eng.dispose()


def test_new_database_from_the_revisions_matches_the_models(tmp_path):
    """Fails when models.py changes without a revision (docs/service.md: adding a revision)."""
    eng = make_engine(f"sqlite:///{tmp_path / 'new.sqlite'}")
    with eng.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn, opts={"compare_type": False}), Base.metadata)
    assert diff == [], f"models.py and the migrations differ: add a revision ({diff})"
    eng.dispose()


def test_upgraded_old_database_matches_the_models(old_db):
    eng = make_engine(f"sqlite:///{old_db}")
    with eng.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn, opts={"compare_type": False}), Base.metadata)
    assert diff == []
    eng.dispose()


def test_a_database_that_already_has_the_automation_tables_upgrades(old_db):
    """main's create_all between the merges of issue 15 and of the migrations made those tables already."""
    from backend.storage.automation import DeliveryRow, IdempotencyRow, WebhookRow

    eng = create_engine(f"sqlite:///{old_db}")
    Base.metadata.create_all(eng, tables=[IdempotencyRow.__table__, WebhookRow.__table__, DeliveryRow.__table__])
    eng.dispose()
    eng = make_engine(f"sqlite:///{old_db}")
    assert current_revision(eng) == head_revision()
    with eng.connect() as conn:
        assert compare_metadata(MigrationContext.configure(conn, opts={"compare_type": False}), Base.metadata) == []
    eng.dispose()
