"""Real data: the EMPS ball-screw axis (Janot, Gautier, Brunot 2019)."""

from __future__ import annotations

import pytest

from backend.analysis.diagnosis import diagnose

from .conftest import SHARED_REAL

EMPS = SHARED_REAL / "emps"
pytestmark = pytest.mark.skipif(not (EMPS / "emps_estimation.csv").exists(),
                                reason=f"shared EMPS data not found at {EMPS}")
MODEL = {"kind": "linear_axis", "input_column": "force_N", "position_column": "q_meas_m"}


@pytest.fixture(scope="module")
def report():
    return diagnose(EMPS / "emps_estimation.csv", MODEL, EMPS / "emps_validation_pulses.csv")


def test_published_idim_ls_numbers_are_reproduced(report):
    ref = report.reference
    assert ref["coulomb_fit_error_percent"] == pytest.approx(4.0834, abs=0.1)
    assert ref["coulomb_held_out_error_percent"] == pytest.approx(5.9824, abs=0.1)
    coul = next(e for e in report.effects if e.name == "coulomb_friction")
    assert coul.params["mass_kg"] == pytest.approx(95.1089, rel=0.01)
    assert coul.params["coulomb_n"] == pytest.approx(20.3935, rel=0.02)


def test_coulomb_ranks_first_and_meets_the_target(report):
    assert report.effects[0].name == "coulomb_friction"
    assert report.effects[0].error_after <= 1.1 * 5.98
    assert report.found == ["coulomb_friction"]


def test_linear_model_fails_at_low_speed_and_reversals(report):
    reg = report.gap.signals["force"].regimes
    assert reg["low_speed"].ratio_to_overall > 1.3
    assert reg["reversal"].ratio_to_overall > 1.3
    assert reg["high_speed"].ratio_to_overall < 1.0
