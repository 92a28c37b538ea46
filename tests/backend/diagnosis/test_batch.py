"""diagnose-batch over a folder, and the same answers on every engine (in process, local
processes, a Dask cluster of two workers)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from backend.analysis.diagnosis.batch import diagnose_batch
from backend.analysis.diagnosis.benchmark import make_case
from backend.analysis.diagnosis.parallel import run_jobs
from backend.cli import main

from .test_robust import _axis_log

MODEL = {"kind": "linear_axis", "input_column": "f", "position_column": "q", "decimation": 1,
         "drop_start_samples": 5, "position_filter_hz": 10.0}


def _csv(path, cols):
    names = list(cols)
    rows = np.column_stack([cols[n] for n in names])
    path.write_text(",".join(names) + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")


def _case_digest(args) -> list[float]:
    index, seed = args
    log = make_case(index, seed, ("coulomb_friction",), duration_s=0.4)[0]
    return [float(np.sum(log["theta_rad"])), float(np.sum(log["current_a"]))]


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / "fleet"
    d.mkdir()
    _csv(d / "axis_a.csv", _axis_log(n=1500, seed=1))
    (d / "set_b").mkdir()
    _csv(d / "set_b" / "run1.csv", _axis_log(n=1000, seed=2))
    _csv(d / "set_b" / "run2.csv", _axis_log(n=1000, seed=3))
    (d / "broken.csv").write_text("t_s,f\n0,1\n")
    (tmp_path / "m.json").write_text(json.dumps(MODEL))
    return d


def test_batch_summary_and_a_two_worker_dask_cluster(folder, capsys):
    from distributed import Client, LocalCluster

    rc = main(["diagnose-batch", str(folder), "--model", str(folder.parent / "m.json"), "--json", "--quiet",
               "--workers", "1", "--summary-only"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    names = [it["name"] for it in doc["items"]]
    assert names == ["axis_a.csv", "broken.csv", "set_b/"]
    assert doc["summary"]["logs"] == 3 and doc["summary"]["failed"] == 1
    broken = doc["items"][1]
    assert "missing column" in broken["error"] and "q" in broken["error"]
    assert doc["items"][0]["found"][0] == "coulomb_friction" and len(doc["items"][2]["runs"]) == 2
    with LocalCluster(n_workers=2, processes=False, threads_per_worker=1, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        rep = diagnose_batch(folder, folder.parent / "m.json", cluster=client, keep_reports=False)
        jobs = [(i, 11) for i in range(4)]
        on_dask = run_jobs(_case_digest, jobs, cluster=client)
    assert [it.model_dump() for it in rep.items] == doc["items"]
    assert on_dask == run_jobs(_case_digest, jobs, workers=1)
