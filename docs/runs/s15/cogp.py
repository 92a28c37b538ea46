"""The detent test on named cases, per period count (issue 12, fifteenth session).

usage: CODE=dir DUR=10 python cogp.py OUT.pkl GEN:SEED:I ...
Runs engine.diagnose on benchmark.make_case up to the drive refit (as docs/runs/s13/capture.py, at DUR s),
then the detent test (detent.detent_evidence) and both directions at every period count
(detent._fit_and_test, as docs/runs/s14/perp.py). Prints one line per case; OUT.pkl keeps the records and
the captured inputs (data, drive, blocks) for later what-ifs."""
import copy, os, pickle, sys

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis import detent as D
from backend.analysis.diagnosis import motor_diagnose as MD
from backend.analysis.diagnosis.cogging import torque_rows
from backend.analysis.diagnosis.engine import diagnose
from backend.analysis.diagnosis.quant import reading_step
from backend.analysis.diagnosis.split import NESTED_PATTERN, run_blocks


class Stop(Exception):
    pass


box, orig = {}, MD.refit_drive


def grab(fitter, tol, keys):
    orig(fitter, tol, keys=keys)
    box["drive"], box["data"] = copy.deepcopy(fitter.pred.drive), fitter.pred.data
    raise Stop


MD.refit_drive = grab
dur = float(os.environ.get("DUR", 10.0))
out = []
for spec in sys.argv[2:]:
    gen, seed, i = spec.split(":"); seed, i = int(seed), int(i)
    names = B.case_plan(18, seed)[i]
    log, eff, *_ = B.make_case(i, seed, names, dur, gen)
    box.clear()
    try:
        diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    except Stop:
        pass
    data, drive = box["data"], box["drive"]
    block = max(min(int(round(1.0 / data.dt_s)), len(data) // 4), 2 * (50 + 25) + 30)
    bl = run_blocks(data.run_ranges, block, NESTED_PATTERN)
    fr = torque_rows(data, drive, bl["fit"], data.run_ranges, D.CLUSTER_S)
    sr = torque_rows(data, drive, bl["choice"], data.run_ranges, D.CLUSTER_S)
    tp = eff.get("cogging_torque") or {}
    rec = dict(gen=gen, seed=seed, i=i, names=list(names), eff=eff, true_p=tp.get("periods_per_rev", tp.get("per_rev")),
               data=data, drive=drive, fit=bl["fit"], choice=bl["choice"], test=bl["test"], rows={})
    step = reading_step(data.theta_rad) * drive.gear_ratio
    rec["step"], rec["p_max"] = step, D.resolved_periods(step)
    if fr is not None and sr is not None:
        for p in range(1, D.resolved_periods(step) + 1):
            f, r = D._fit_and_test(fr, sr, p, data.dt_s), D._fit_and_test(sr, fr, p, data.dt_s)
            rec["rows"][p] = tuple(None if x is None else (x[0], x[2]["beta"], x[2]["t"]) for x in (f, r))
    rec["ev"] = {k: v for k, v in D.detent_evidence(data, bl["fit"], data, bl["choice"], drive).items() if k != "evidence"}
    out.append(rec)
    ev, tpp = rec["ev"], rec["true_p"]
    at = rec["rows"].get(int(tpp)) if tpp else None
    fmt = lambda x: "-" if x is None else "share %.2f beta %.2f t %.1f" % x
    print(gen, seed, i, names, "true p", tpp, "p_max", rec["p_max"], "| found", ev.get("found"), "p", ev.get("periods_per_rev"),
          "share %.2f" % ev.get("share_fit", float("nan")), "beta %.2f t %.1f" % (ev.get("beta", float("nan")), ev.get("t", float("nan"))),
          "crossed t %.1f" % ev.get("t_crossed", float("nan")), "| at true p: fwd", fmt(at[0]) if at else "-",
          "rev", fmt(at[1]) if at else "-", flush=True)
pickle.dump(out, open(sys.argv[1], "wb"))
