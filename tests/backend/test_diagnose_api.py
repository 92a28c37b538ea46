"""The diagnosis over the API: same inputs as the CLI; bad input is a 422 naming what is wrong."""

import csv
import io

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings
from sim.effects import CoulombFriction, Rig
from sim.params import NOMINAL
from sim.plant import Plant


@pytest.fixture
def client(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # reports go to ./var/reports
    with TestClient(create_app(Settings(db_url=f"sqlite:///{tmp_path / 'd.sqlite'}", sim_realtime=False))) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('t', 'admin')}"
        yield c


def model_doc():
    d = NOMINAL
    return {"kind": "dc_motor_gear", "resistance_ohm": d.resistance_ohm, "inductance_h": d.inductance_h,
            "torque_constant_nm_per_a": d.torque_constant_nm_per_a,
            "back_emf_constant_v_s_per_rad": d.back_emf_constant_v_s_per_rad, "inertia_kg_m2": d.inertia_kg_m2,
            "viscous_damping_nm_s_per_rad": d.viscous_damping_nm_s_per_rad, "gear_ratio": d.gear_ratio,
            "supply_voltage_v": d.supply_voltage_v}


def log_csv():
    rng = np.random.default_rng(3)
    u = np.repeat(rng.uniform(-3, 3, 41), 100)[:4000]
    tr = Plant(Rig(effects=(CoulombFriction(torque_nm=4e-4),)), seed=1).run(u)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["t_s", "voltage_v", "current_a", "theta_rad"])
    for row in zip(tr["t_s"], tr["voltage_v"], tr["current_a"], tr["theta_rad"], strict=True):
        w.writerow([f"{x:.9g}" for x in row])
    return buf.getvalue()


def test_diagnose_endpoint_ranks_the_hidden_effect_first(client, tmp_path):
    r = client.post("/api/v1/diagnose", json={"log_csv": log_csv(), "model": {**model_doc(), "drive_tolerance": 0.0},
                                              "report_name": "t1"})
    assert r.status_code == 200, r.text
    rep = r.json()
    assert rep["effects"][0]["name"] in ("coulomb_friction", "stribeck_friction")
    assert rep["effects"][0]["shrink"] > 0.3
    assert (tmp_path / "var" / "reports" / "t1" / "diagnosis.json").exists()


def test_diagnose_endpoint_names_a_missing_column(client):
    bad = "t_s,voltage_v,current_a\n0,0,0\n0.002,1,0\n"
    r = client.post("/api/v1/diagnose", json={"log_csv": bad, "model": model_doc()})
    assert r.status_code == 422
    assert "missing column(s) theta_rad" in r.text


def test_diagnose_endpoint_takes_several_runs(client):
    text = log_csv()
    lines = text.splitlines()
    head, rows = lines[0], lines[1:]
    runs = [head + "\n" + "\n".join(rows[:1200]) + "\n", head + "\n" + "\n".join(rows[2800:]) + "\n"]
    r = client.post("/api/v1/diagnose", json={"log_csv": runs, "model": {**model_doc(), "drive_tolerance": 0.0},
                                              "report_name": "t2"})
    assert r.status_code == 200, r.text
    assert r.json()["split"]["runs"] == [[0, 1200], [1200, 2400]]
