"""The two friction laws beside a play per named case (issue 12, fifteenth session): usage
CODE=dir DUR=10 python playlaw.py GEN:SEED:I ... -> JSON lines: truth, answer, the fitted Stribeck curve of the pair
(stribeck_friction, backlash) and the errors and t of both laws' pairs with the play, the top motor speed."""
import json, os, sys
sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis.engine import diagnose

dur = float(os.environ.get("DUR", 10.0))
for spec in sys.argv[1:]:
    gen, seed, i = spec.split(":"); seed, i = int(seed), int(i)
    names = B.case_plan(18, seed)[i]
    log, eff, *_ = B.make_case(i, seed, names, dur, gen)
    rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    pairs = {"+".join(p.names): {"e": p.error_after, "t": p.significance, "params": p.params} for p in rep.pairs
             if "backlash" in p.names and set(p.names) & {"coulomb_friction", "stribeck_friction"}}
    single = {e.name: {"e": e.error_after, "params": e.params} for e in rep.effects
              if e.name in ("coulomb_friction", "stribeck_friction", "backlash")}
    print(json.dumps({"gen": gen, "seed": seed, "i": i, "truth": list(names), "found": rep.found, "pairs": pairs,
                      "single": single, "true": {k: eff.get(k) for k in names},
                      "warn": [w[:160] for w in rep.warnings if "stribeck" in w or "coulomb" in w]}), flush=True)
