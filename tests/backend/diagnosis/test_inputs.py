"""Clear errors for bad logs and model files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from backend.analysis.diagnosis import diagnose
from backend.analysis.diagnosis.logio import check_log, log_from_arrays, parse_model, read_log, read_model

from .conftest import sim_log


def _write_csv(path, cols: dict[str, np.ndarray]) -> None:
    names = list(cols)
    rows = np.column_stack([cols[n] for n in names])
    path.write_text(",".join(names) + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")


def test_missing_column_is_named(tmp_path, model_doc):
    log = sim_log(n=600)
    del log["voltage_v"]
    _write_csv(tmp_path / "log.csv", log)
    with pytest.raises(ValueError, match="missing column.*voltage_v"):
        diagnose(tmp_path / "log.csv", model_doc)


def test_non_monotonic_time_is_rejected():
    log = sim_log(n=600)
    log["t_s"][300] = log["t_s"][299]
    with pytest.raises(ValueError, match="not strictly increasing at row 300"):
        check_log(log_from_arrays(log), ("t_s", "voltage_v", "current_a", "theta_rad"))


def test_nan_is_rejected(tmp_path):
    log = sim_log(n=600)
    log["theta_rad"][123] = np.nan
    _write_csv(tmp_path / "log.csv", log)
    with pytest.raises(ValueError, match="theta_rad has 1 NaN.*row 123"):
        check_log(read_log(tmp_path / "log.csv"), ("t_s", "voltage_v", "current_a", "theta_rad"))


def test_wrong_unit_field_in_model_file(tmp_path, model_doc):
    doc = dict(model_doc)
    doc["resistance_mohm"] = doc.pop("resistance_ohm") * 1e3
    (tmp_path / "m.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="unknown field 'resistance_mohm' \\(wrong unit"):
        read_model(tmp_path / "m.json")


def test_model_without_kind_and_negative_value():
    with pytest.raises(ValueError, match="'kind'"):
        parse_model({"resistance_ohm": 1.0})
    with pytest.raises(ValueError, match="mass_kg: Input should be a valid number"):
        parse_model({"kind": "linear_axis", "input_column": "f", "position_column": "q", "mass_kg": "heavy"})
