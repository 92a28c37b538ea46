"""The benchmark cases named GEN:SEED:I, diagnosed (the shared part of vetocases.py, playlaw.py, levelcases.py).

``diagnosed(argv)`` yields (gen, seed, i, names, eff, report) per spec, the tree imported from ``CODE`` (default
/work/main), logs of ``DUR`` s (default 10), as ``laseralign diagnose-benchmark`` makes and diagnoses them."""
import os
import sys

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B  # noqa: E402
from backend.analysis.diagnosis.engine import diagnose  # noqa: E402


def diagnosed(specs):
    dur = float(os.environ.get("DUR", 10.0))
    for spec in specs:
        gen, seed, i = spec.split(":")
        seed, i = int(seed), int(i)
        names = B.case_plan(18, seed)[i]
        log, eff, *_ = B.make_case(i, seed, names, dur, gen)
        yield gen, seed, i, names, eff, diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
