"""The diagnosis's answer on named benchmark cases: usage cases.py GEN:SEED:I ... (JSON lines; CODE as in ab.py)"""
import json
import os
import sys

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis.engine import diagnose

for spec in sys.argv[1:]:
    gen, seed, i = spec.split(":")
    seed, i = int(seed), int(i)
    names = B.case_plan(18, seed)[i]
    log, eff, *_ = B.make_case(i, seed, names, float(os.environ.get("DUR", 6.0)), gen)
    rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    print(json.dumps({"gen": gen, "seed": seed, "i": i, "names": list(names), "found": rep.found,
                      "cogging": rep.cogging.get("found")}), flush=True)
