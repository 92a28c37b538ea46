import json
import os
import sys
import time

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis.engine import diagnose

gen, seed, i = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
names = B.case_plan(18, seed)[i]
log, *_ = B.make_case(i, seed, names, float(os.environ.get("DUR", 6.0)), gen)
t0=time.time()
rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
print(gen, seed, i, names, "->", rep.found, f"{time.time()-t0:.1f}s")
for w in rep.warnings:
    if "nested" in w or "stribeck" in w: print("  W:", w[:300])
for p in rep.pairs[:6]:
    print("  pair", p.names, f"{p.error_after:.5f} t={p.significance:.2f}")
for p in rep.pairs[:2]:
    print(p.names, json.dumps(p.params)[:600])
print(json.dumps({k: v for k, v in B.make_case(i, seed, names, float(os.environ.get("DUR", 6.0)), gen)[1].items()})[:400])
print("sig", rep.significance, "ranked", [(e.name, round(e.error_after,5)) for e in rep.effects[:5]])
print("cogging", json.dumps(rep.cogging)[:800])
print("quant", json.dumps(rep.quantization)[:300])
for w in rep.warnings: print("  W:", w[:250])
