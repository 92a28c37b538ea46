"""The fitted Stribeck velocity of each case's best single effect against the log's top motor speed (issue 12,
seventeenth session): how far the true curves found alone sit from LEVEL_VELOCITY_SHARE.

usage: CODE=dir python curve_share.py RULECASES.jsonl ...   (the output of rulecases.py; PLAN and DUR from it / 10 s)"""
import json, os, sys

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
import numpy as np
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis import engine as E
from backend.analysis.diagnosis.motor import MotorData

DUR = float(os.environ.get("DUR", 10.0))


def top_speed(gen: str, seed: int, i: int, plan: int) -> float:
    names = B.case_plan(plan, seed)[i]
    log, *_ = B.make_case(i, seed, names, DUR, gen)
    model = E._as_model(B.GENERATORS[gen].model_doc())
    data = MotorData.from_log(E._prepare(E._as_log(log, E.required_columns(model), E.position_column(model)), model))
    return float(np.max(np.abs(data.speed_causal_rad_s))) * model.gear_ratio  # = motor_fit.top_motor_speed_rad_s


for path in sys.argv[1:]:
    for line in open(path):
        r = json.loads(line)
        best = r.get("best") or {}
        if best.get("name") != "stribeck_friction":
            continue
        gen, seed, i = r["case"].split(":")
        w = top_speed(gen, int(seed), int(i), r.get("plan", 18))
        v = best["params"]["stribeck_velocity_rad_s"]
        print(f"{r['case']:16s} true={'+'.join(r['true']):40s} found={'+'.join(r['found']):40s} "
              f"velocity {v:8.1f} rad/s = {v / w:.3f} of top {w:.0f}")
