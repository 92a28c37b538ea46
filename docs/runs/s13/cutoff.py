"""detent_evidence on captured inputs (capture.py) at other weight cutoffs: usage cutoff.py SHARE PKL ...

SHARE replaces cogging.CUTOFF_SHARE inside the detent test's weights (slow_weights). Prints per case
the answer, the period count and the found_by, as JSON lines."""
import json
import os
import pickle
import sys

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import cogging as C
from backend.analysis.diagnosis import detent as D

C.CUTOFF_SHARE = float(sys.argv[1])
for path in sys.argv[2:]:
    for c in pickle.load(open(path, "rb")):
        data = c["data"]
        ev = D.detent_evidence(data, c["fit"], data, c["choice"], c["drive"])
        tp = c["eff"].get("cogging_torque") or {}
        print(json.dumps({"gen": c["gen"], "seed": c["seed"], "i": c["i"], "names": list(c["names"]),
                          "true_p": tp.get("periods_per_rev", tp.get("per_rev")), "found": ev.get("found"),
                          "p": ev.get("periods_per_rev"), "by": ev.get("found_by", ""), "t": ev.get("t"),
                          "share": ev.get("share_fit")}), flush=True)
