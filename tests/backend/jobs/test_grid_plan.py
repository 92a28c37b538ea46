"""The flatness_grid plan on the simulated world: heights, drift check and drift correction."""

import asyncio

import numpy as np

from api_schema.jobs import JobCreate, RectangularGrid
from backend.jobs.devices import open_node
from backend.jobs.results import job_results
from backend.jobs.runner import JobRunner
from backend.plans.jobs import job_plan
from backend.settings import Settings


def run_grid(repo, drift_mm_per_s, correct):
    settings = Settings(sim_realtime=False)  # the simulator behind the protocol, in lockstep
    spec = JobCreate(kind="flatness_grid", unattended=True, drift_correct=correct,
                     grid=RectangularGrid(rows=2, columns=2, spacing_x_mm=3000, spacing_y_mm=3000),
                     transmitter_x_mm=settings.sim_tx_x_mm, transmitter_y_mm=settings.sim_tx_y_mm)

    async def main():
        node = await open_node(settings, lambda doc: None)
        node.world.laser_drift_mm_per_s = drift_mm_per_s
        runner = JobRunner(repo, {"default": node}, job_plan)
        await runner.start()
        job_id = runner.submit(spec)
        for _ in range(30000):  # bounded: at most 300 s
            if repo.job(job_id).state in ("completed", "failed"):
                break
            await asyncio.sleep(0.01)
        await runner.stop()
        await node.close()
        return job_id, node

    job_id, node = asyncio.run(main())
    world, ex = node.world, node
    job = repo.job(job_id)
    pts = repo.points(job_id)
    truth = np.array([float(world.surface_height_mm(ex.placements[p.index].x_mm, ex.placements[p.index].y_mm))
                      for p in pts])
    return job, pts, truth


def test_grid_revisits_the_first_point_and_corrects_the_drift(repo):
    drift = 0.002  # mm/s: 2 um per second of job time
    job, pts, truth = run_grid(repo, drift, correct=True)
    assert job.state == "completed", job.error
    revisits = job.result["drift_revisits"]
    assert len(revisits) == 1
    res = job_results(pts, None, revisits=revisits, correct=True)
    assert res["drift"]["drift_mm"] < -0.01  # the laser rises, so heights (-v) fall: the drift is seen
    meas = np.array([p.height_mm for p in pts])
    raw_err = np.abs((meas - meas[0]) - (truth - truth[0])).max()
    seq = np.array([p.sequence for p in pts], dtype=float)
    corrected = meas - res["drift"]["rate_mm_per_point"] * (seq - seq[0])
    corr_err = np.abs((corrected - corrected[0]) - (truth - truth[0])).max()
    assert corr_err < raw_err / 3
