"""The XL330 pendulum logs (shared/data/real/xl330_pendulum, Rhoban "Better Actuator Models") as
runs for ``linear_axis`` diagnosis, and the study of issue 12 (``python -m
backend.analysis.diagnosis.xl330 [DIR] --json``).

The servo's firmware gives the voltage (README): duty = error_gain kp (goal - position), saturated at
+-1, V = duty * input_volts. The motor torque is K_T / R (V - K_T w) (DC motor, inductance
negligible), so with ``input_scale = K_T / R`` the inverse dynamic model reads
K_T/R V = J qdd + (b + K_T^2/R) qd + friction + m g l sin(q + q0): the back-EMF shows as viscous
friction, K_T^2/R of it. Only logs with the torque enabled throughout are used (in
``lift_and_drop`` the bridge is off for phases: no voltage and no back-EMF braking either, another
model). Each log is resampled on a uniform 5 ms grid by holding the last reading (the encoder grid
stays intact).
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

from .logio import Log

ERROR_GAIN = (4096 / (2 * math.pi)) / (256 * 885)
DT_S = 0.005
TRAJECTORIES = ("sin_sin", "up_and_down", "sin_time_square")


def load_run(path: Path, kp: float, dt_s: float = DT_S) -> Log:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    col = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    t = col["timestamp"] - col["timestamp"][0]
    grid = np.arange(0.0, t[-1], dt_s)
    k = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)
    pos, goal, vin = col["position"][k], col["goal_position"][k], col["input_volts"][k]
    duty = np.clip(ERROR_GAIN * kp * (goal - pos), -1.0, 1.0)
    return Log(columns={"t_s": grid, "voltage_v": duty * vin, "position_rad": pos, "speed_rad_s": col["speed"][k]},
               source=str(path))


def load_runs(directory: Path, trajectories=TRAJECTORIES) -> list[Log]:
    with (directory / "index.csv").open(newline="") as fh:
        index = list(csv.DictReader(fh))
    return [load_run(directory / "raw_csv" / (r["file"].rsplit(".", 1)[0] + ".csv"), float(r["kp"]))
            for r in index if r["trajectory"] in trajectories]


def published(directory: Path) -> dict[str, float]:
    return json.loads((directory / "published_params" / "m1.json").read_text())


def model_doc(directory: Path, gravity: bool) -> dict:
    p = published(directory)
    doc = {"kind": "linear_axis", "input_column": "voltage_v", "position_column": "position_rad",
           "input_scale": p["kt"] / p["R"], "decimation": 1, "drop_start_samples": 10}
    if gravity:
        doc.update(known_load_sin_n=0.49 * 9.81 * 0.10, known_load_zero=p["q_offset"])
    return doc


def study(directory: Path) -> dict:
    from .engine import diagnose

    p = published(directory)
    runs = load_runs(directory)
    out = {"runs": len(runs), "published_m1": {"coulomb_nm": p["friction_base"], "viscous_nm_s_per_rad":
                                                 p["friction_viscous"], "back_emf_damping_nm_s_per_rad":
                                                 p["kt"] ** 2 / p["R"], "armature_kg_m2": p["armature"],
                                                 "pendulum_inertia_kg_m2": 0.49 * 0.10**2}}
    for label, grav in (("without_gravity", False), ("with_known_gravity", True)):
        rep = diagnose(runs, model_doc(directory, grav), progress=lambda s: print(s, file=sys.stderr))
        coul = next(e for e in rep.effects if e.name == "coulomb_friction")
        out[label] = {
            "found": rep.found, "explained": rep.explained, "unexplained": rep.unexplained,
            "gap_summary": rep.gap.summary, "worst_regimes": rep.gap.worst_regimes,
            "position_regimes": {k: v.ratio_to_overall for k, v in rep.gap.signals["force"].regimes.items()
                                 if k.startswith("position")},
            "nominal_error_percent": coul.error_before, "shrink_test": rep.shrink_test,
            "effects": [(e.name, round(e.error_after, 3), round(e.shrink, 3)) for e in rep.effects],
            "coulomb_fit": {k: v for k, v in coul.params.items()},
            "viscous_minus_back_emf_nm_s_per_rad": coul.params.get("viscous_friction_n_s_per_m", float("nan"))
            - p["kt"] ** 2 / p["R"],
            "position_filter_hz": rep.reference.get("position_filter_hz"),
            "quantization": rep.quantization, "warnings": rep.warnings}
    return out


if __name__ == "__main__":  # pragma: no cover - a study, printed for docs/diagnosis.md
    d = Path(sys.argv[1]) if len(sys.argv) > 1 and not sys.argv[1].startswith("-") else \
        Path(__file__).resolve().parents[4] / "shared" / "data" / "real" / "xl330_pendulum"
    print(json.dumps(study(d), indent=2, default=float))
