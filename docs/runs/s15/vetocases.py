"""The detent's friction-law veto per named case (issue 12, fifteenth session).

usage: CODE=dir DUR=10 python vetocases.py GEN:SEED:I ...  -> JSON lines: the answer, whether the veto fired
(its warning), the breakaway column's t, the single errors of the two laws and the pairs with cogging."""
import json
import sys

from casegen import diagnosed

for gen, seed, i, names, eff, rep in diagnosed(sys.argv[1:]):
    single = {e.name: e.error_after for e in rep.effects}
    pairs = {"+".join(p.names): [p.error_after, p.significance] for p in rep.pairs
             if set(p.names) & {"coulomb_friction", "stribeck_friction"}}
    veto = [w for w in rep.warnings if w.startswith("stribeck_friction replaced by coulomb_friction: beside the detent")]
    print(json.dumps({"gen": gen, "seed": seed, "i": i, "truth": list(names), "found": rep.found, "veto": bool(veto),
                      "cog_found": rep.cogging.get("found"), "breakaway_t": rep.cogging.get("breakaway_t"),
                      "p": rep.cogging.get("periods_per_rev"), "e_coulomb": single.get("coulomb_friction"),
                      "e_stribeck": single.get("stribeck_friction"),
                      "pairs": pairs, "true": {k: eff.get(k) for k in names}}), flush=True)
