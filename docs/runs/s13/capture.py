"""The detent test's inputs per benchmark case, without the effect fits: usage capture.py GEN SEED [SEED ...]

Runs engine.diagnose on benchmark.make_case up to the drive refit (motor_fit.refit_drive), then stops
(a wrapper raises) and stores what motor_diagnose passes to detent.detent_evidence: the data, the
nested split's fit / choice / test ranges (split.run_blocks, as motor_diagnose cuts them) and the
refitted drive. Output: /work/runs/s13/cap/GEN_SEED.pkl (a list of dicts, one per case)."""
import os
import pickle
import sys

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
import copy

from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis import motor_diagnose as MD
from backend.analysis.diagnosis.engine import diagnose
from backend.analysis.diagnosis.split import NESTED_PATTERN, run_blocks


class Stop(Exception):
    pass


box = {}
orig = MD.refit_drive


def grab(fitter, tol, keys):
    out = orig(fitter, tol, keys=keys)
    box["drive"] = copy.deepcopy(fitter.pred.drive)
    box["data"] = fitter.pred.data
    raise Stop


MD.refit_drive = grab
gen = sys.argv[1]
os.makedirs("/work/runs/s13/cap", exist_ok=True)
for seed in map(int, sys.argv[2:]):
    rows = []
    for i, names in enumerate(B.case_plan(18, seed)):
        log, eff, *_ = B.make_case(i, seed, names, 6.0, gen)
        box.clear()
        try:
            diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
        except Stop:
            pass
        data = box["data"]
        block = max(min(int(round(1.0 / data.dt_s)), len(data) // 4), 2 * (50 + 25) + 30)
        bl = run_blocks(data.run_ranges, block, NESTED_PATTERN)
        rows.append(dict(gen=gen, seed=seed, i=i, names=names, eff=eff, data=data, drive=box["drive"],
                         fit=bl["fit"], choice=bl["choice"], test=bl["test"]))
        print(gen, seed, i, names, flush=True)
    with open(f"/work/runs/s13/cap/{gen}_{seed}.pkl", "wb") as f:
        pickle.dump(rows, f)
