"""Per period count, both directions of the detent test on captured inputs (docs/runs/s13/capture.py):
usage [ONLY=cogging] perp.py OUT.pkl PKL ...  -> a list of {gen, seed, i, names, true_p, step, rows: {p: (fwd, rev)}}
with fwd / rev = (share on the train blocks, beta, t) of harmonics 1-3 fitted on one block set and
tested on the other (detent._fit_and_test), for p = 1 .. resolved_periods."""
import os
import pickle
import sys

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import detent as D
from backend.analysis.diagnosis.cogging import torque_rows
from backend.analysis.diagnosis.quant import reading_step

out = []
for path in sys.argv[2:]:
    for c in pickle.load(open(path, "rb")):
        data, drive = c["data"], c["drive"]
        fr = torque_rows(data, drive, c["fit"], data.run_ranges, D.CLUSTER_S)
        sr = torque_rows(data, drive, c["choice"], data.run_ranges, D.CLUSTER_S)
        tp = c["eff"].get("cogging_torque") or {}
        if os.environ.get("ONLY") == "cogging" and not tp:
            continue
        rec = {"gen": c["gen"], "seed": c["seed"], "i": c["i"], "names": list(c["names"]),
               "true_p": tp.get("periods_per_rev", tp.get("per_rev")), "rows": {}}
        if fr is not None and sr is not None:
            step = reading_step(data.theta_rad) * drive.gear_ratio
            rec["step"] = step
            for p in range(1, D.resolved_periods(step) + 1):
                f, r = D._fit_and_test(fr, sr, p, data.dt_s), D._fit_and_test(sr, fr, p, data.dt_s)
                rec["rows"][p] = tuple(None if x is None else (x[0], x[2]["beta"], x[2]["t"]) for x in (f, r))
        rec["ev"] = {k: v for k, v in D.detent_evidence(data, c["fit"], data, c["choice"], drive).items()
                     if k != "evidence"}
        out.append(rec)
        print(len(out), rec["gen"], rec["seed"], rec["i"], flush=True, file=sys.stderr)
pickle.dump(out, open(sys.argv[1], "wb"))
