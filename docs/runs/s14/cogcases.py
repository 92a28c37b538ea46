"""Cogging evidence per named case: usage cogcases.py GEN:SEED:I ... (JSON lines; CODE env)"""
import json, os, sys
sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis.engine import diagnose
for spec in sys.argv[1:]:
    gen, seed, i = spec.split(":"); seed, i = int(seed), int(i)
    names = B.case_plan(18, seed)[i]
    log, eff, *_ = B.make_case(i, seed, names, 6.0, gen)
    rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    c = {k: v for k, v in rep.cogging.items() if k != "evidence"}
    print(json.dumps({"gen": gen, "seed": seed, "i": i, "names": list(names), "found": rep.found,
                      "true": eff.get("cogging_torque"), "cog": c,
                      "warn": [w[:200] for w in rep.warnings if "cogging" in w or "detent" in w]}), flush=True)
