"""Capture the detent test's inputs of named cases (issue 12, sixteenth session).

usage: CODE=dir DUR=10 python capture.py OUT.pkl GEN:SEED:I ...
As docs/runs/s15/cogp.py: engine.diagnose on benchmark.make_case (18-case plans) up to the drive refit; keeps the
data, the refitted drive, the nested blocks and the true effects per case, for what-ifs of the detent test."""
import copy, os, pickle, sys

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis import motor_diagnose as MD
from backend.analysis.diagnosis.engine import diagnose
from backend.analysis.diagnosis.split import NESTED_PATTERN, run_blocks


class Stop(Exception):
    pass


box, orig = {}, MD.refit_drive


def grab(fitter, tol, keys):
    orig(fitter, tol, keys=keys)
    box["drive"], box["data"] = copy.deepcopy(fitter.pred.drive), fitter.pred.data
    raise Stop


MD.refit_drive = grab


def captured(spec: str, dur: float) -> dict:
    """One named case GEN:SEED:I (an 18-case plan), diagnosed up to the drive refit: data, drive, blocks, truth."""
    gen, seed, i = spec.split(":"); seed, i = int(seed), int(i)
    names = B.case_plan(18, seed)[i]
    log, eff, *_ = B.make_case(i, seed, names, dur, gen)
    box.clear()
    try:
        diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    except Stop:
        pass
    data = box["data"]
    block = max(min(int(round(1.0 / data.dt_s)), len(data) // 4), 2 * (50 + 25) + 30)
    bl = run_blocks(data.run_ranges, block, NESTED_PATTERN)
    return dict(gen=gen, seed=seed, i=i, names=list(names), eff=eff, data=data, drive=box["drive"], blocks=bl)


if __name__ == "__main__":
    out = []
    for spec in sys.argv[2:]:
        out.append(captured(spec, float(os.environ.get("DUR", 10.0))))
        print(spec, tuple(out[-1]["names"]), flush=True)
    pickle.dump(out, open(sys.argv[1], "wb"))
