"""Per case the answer of the diagnosis, and the crossed test of a near-miss pair when it fired (thirteenth session).
usage: CODE=/path python ab.py GEN SEED [SEED...]  -> JSON lines on stdout, progress on stderr"""
import json
import os
import re
import sys
import time
from multiprocessing import Pool

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B


def one(job):
    gen, seed, i, names = job
    from backend.analysis.diagnosis.engine import diagnose
    t0 = time.time()
    log, effects, drive, kinds, noise = B.make_case(i, seed, names, 6.0, gen)
    try:
        rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    except ValueError as e:
        return dict(gen=gen, seed=seed, i=i, truth=list(names), found=[], alt=None, err=str(e))
    alt = None
    rec = {}
    for w in rep.warnings:
        m = re.search(r"found by the crossed test: on the choice blocks its t = (\S+) is .* it has t = (\S+), together (\S+) ", w)
        if m:
            rec = dict(t=float(m.group(1)), t_rev=float(m.group(2)), t_cross=float(m.group(3)))
    return dict(gen=gen, seed=seed, i=i, truth=list(names), found=list(rep.found), alt=alt, rec=rec, shrink=float(rep.shrink_test if rep.shrink_test is not None else 0.0),
                secs=round(time.time() - t0, 1))

def ok(truth, found):
    if len(truth) == 1:
        return (found[0] if found else "nothing") == truth[0], sorted(set(found) - set(truth))
    return set(truth) <= set(found), []

if __name__ == "__main__":
    gen, seeds = sys.argv[1], [int(s) for s in sys.argv[2:]]
    jobs = [(gen, s, i, n) for s in seeds for i, n in enumerate(B.case_plan(18, s))]
    with Pool(int(os.environ.get("W", "2"))) as pool:
        for k, r in enumerate(pool.imap_unordered(one, jobs)):
            a = ok(r["truth"], r["found"]); r["ok"], r["spur"] = a
            if r["alt"] is not None:
                b = ok(r["truth"], r["alt"]); r["ok_alt"], r["spur_alt"] = b
            print(json.dumps(r), flush=True)
            print(f"{k+1}/{len(jobs)} {r['gen']} {r['seed']}/{r['i']} {'+'.join(r['truth'])} -> {'+'.join(r['found']) or 'nothing'}"
                  f" {r['rec']}", file=sys.stderr, flush=True)
