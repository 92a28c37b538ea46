"""The two friction laws beside a play per named case (issue 12, fifteenth session): usage
CODE=dir DUR=10 python playlaw.py GEN:SEED:I ... -> JSON lines: truth, answer, the fitted Stribeck curve of the pair
(stribeck_friction, backlash) and the errors and t of both laws' pairs with the play, the top motor speed."""
import json
import sys

from casegen import diagnosed

for gen, seed, i, names, eff, rep in diagnosed(sys.argv[1:]):
    pairs = {"+".join(p.names): {"e": p.error_after, "t": p.significance, "params": p.params} for p in rep.pairs
             if "backlash" in p.names and set(p.names) & {"coulomb_friction", "stribeck_friction"}}
    single = {e.name: {"e": e.error_after, "params": e.params} for e in rep.effects
              if e.name in ("coulomb_friction", "stribeck_friction", "backlash")}
    print(json.dumps({"gen": gen, "seed": seed, "i": i, "truth": list(names), "found": rep.found, "pairs": pairs,
                      "single": single, "true": {k: eff.get(k) for k in names},
                      "warn": [w[:160] for w in rep.warnings if "stribeck" in w or "coulomb" in w]}), flush=True)
