"""A play beside an input delay on named cases (issue 12, seventeenth session): the seventeenth session's
spurious play-or-delay singles against the true delay + play pairs, for the next session.

usage: CODE=dir DUR=10 python playdelay.py OUT.jsonl PLAN:GEN:SEED:I ...   (2 worker processes)
Per case: the truth with its parameters, the found effects, the (delay, play) pairs in either order with their
held-out error, t, every fitted parameter and uncertainty, and the best single's error."""
import json, os, sys
from multiprocessing import Pool

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis.engine import diagnose

DUR = float(os.environ.get("DUR", 10.0))


def one(spec):
    plan, gen, seed, i = spec.split(":"); plan, seed, i = int(plan), int(seed), int(i)
    names = B.case_plan(plan, seed)[i]
    log, eff, *_ = B.make_case(i, seed, names, DUR, gen)
    rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    pd = [dict(names=list(p.names), error_after=p.error_after, t=p.significance, params=p.params)
          for p in rep.pairs if set(p.names) == {"input_delay", "backlash"}]
    return dict(case=spec, true=list(names), true_params={k: v for k, v in eff.items() if k != "drive_off_nominal"},
                found=list(rep.found), best=(rep.effects[0].name, rep.effects[0].error_after, rep.effects[0].params),
                pairs=pd, warnings=[w for w in rep.warnings if "backlash" in w or "input_delay" in w])


if __name__ == "__main__":
    with Pool(2) as pool, open(sys.argv[1], "a") as fh:
        for r in pool.imap_unordered(one, sys.argv[2:]):
            fh.write(json.dumps(r) + "\n"); fh.flush()
            print(r["case"], r["true"], "->", r["found"], file=sys.stderr, flush=True)
