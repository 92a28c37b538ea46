"""The Stribeck curve without a breakaway's shape per named case (issue 12, fifteenth session): usage
CODE=dir DUR=10 python levelcases.py GEN:SEED:I ... -> JSON lines: truth, answer, whether
``_level_without_breakaway`` replaced the curve (its warning) and the answer it replaced."""
import json
import sys

from casegen import diagnosed

for gen, seed, i, names, eff, rep in diagnosed(sys.argv[1:]):
    fired = [w for w in rep.warnings if "the fitted curve has no breakaway's shape" in w]
    before = [("stribeck_friction" if f == "coulomb_friction" and k < 2 else f) for k, f in enumerate(rep.found)] \
        if fired else rep.found
    print(json.dumps({"gen": gen, "seed": seed, "i": i, "truth": list(names), "found": rep.found, "fired": bool(fired),
                      "before": before, "note": fired[0][:300] if fired else ""}), flush=True)
