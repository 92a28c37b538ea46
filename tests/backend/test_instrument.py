"""The job's ``instrument`` block (issue 11): what the uncertainty budget may assume beside the
readings (data sheet, floor class) is a JobCreate field, so a served job's U rests on the same
inputs as the accuracy bench's (which passes the pilot survey through it)."""

import numpy as np
import pytest
from pydantic import ValidationError

from api_schema.jobs import Instrument, JobCreate, JobPublic, PointPublic
from backend.analysis.uncertainty import InstrumentSpec
from backend.jobs.results import instrument_spec, job_inputs, job_results


def _job(instrument: dict | None = None) -> tuple[JobPublic, list[PointPublic]]:
    rng = np.random.default_rng(5)
    points = []
    for i in range(9):
        x, y = 5000.0 * (i % 3), 5000.0 * (i // 3)
        h = 1e-4 * x + 0.2 * np.sin(x / 3000.0) * np.cos(y / 4000.0) + rng.normal(0, 0.002)
        points.append(PointPublic(index=i, x_mm=x, y_mm=y, state="measured", height_mm=float(h), spread_mm=0.01,
                                  n_readings=100, sequence=i + 1))
    spec = JobCreate(kind="flatness_grid", grid={"kind": "rectangular", "rows": 3, "columns": 3,
                                                 "spacing_x_mm": 5000, "spacing_y_mm": 5000},
                     instrument=instrument or {})
    job = JobPublic(id=1, kind="flatness_grid", state="completed", device="default", created_at="", updated_at="",
                    points_total=9, points_done=9, spec=spec, result={})
    return job, points


def test_an_empty_block_keeps_the_service_defaults_and_given_fields_replace_them():
    assert instrument_spec(None) == InstrumentSpec() == instrument_spec(Instrument())
    spec = instrument_spec(Instrument(subgrid_slope_rms_mm_per_m=0.5, subgrid_slope_factors=[0.5, 1.5],
                                      tilt_sigma_rad=0.001))
    assert spec.local_slope_rms_mm_per_m == 0.5 and spec.local_slope_factors == (0.5, 1.5)
    assert spec.tilt_sigma_rad == 0.001 and spec.psd_scale_u == InstrumentSpec().psd_scale_u


@pytest.mark.parametrize("block, field", [({"subgrid_slope_rms_mm_per_m": -1}, "subgrid_slope_rms_mm_per_m"),
                                          ({"tilt_sigma_rad": 1.0}, "tilt_sigma_rad"),
                                          ({"slope": 1.0}, "slope")])
def test_a_bad_block_is_refused_naming_the_field(block, field):
    with pytest.raises(ValidationError, match=field):
        JobCreate(kind="flatness_grid", instrument=block)


def test_a_stored_job_s_result_uses_its_instrument_block():
    """A floor surveyed flatter between the grid points than the default class figure (1.5 mm/m):
    a smaller placement term and a smaller U; the default job keeps the default."""
    default_job, points = _job()
    surveyed_job, _ = _job({"subgrid_slope_rms_mm_per_m": 0.2})
    default = job_results(points, None, n_samples=400, **job_inputs(default_job))["references"]["minimum-zone"]
    surveyed = job_results(points, None, n_samples=400, **job_inputs(surveyed_job))["references"]["minimum-zone"]
    assert default["flatness_mm"] == surveyed["flatness_mm"]
    terms = [{r["term"]: r["u_mm"] for r in ref["budget"]} for ref in (default, surveyed)]
    assert terms[1]["placement"] < 0.5 * terms[0]["placement"]
    assert surveyed["expanded_uncertainty_mm"] < default["expanded_uncertainty_mm"]
