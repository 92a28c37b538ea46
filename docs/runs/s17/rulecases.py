"""Named cases diagnosed as diagnose-benchmark does, with the warnings of the friction-law rules (issue 12,
seventeenth session).

usage: CODE=dir DUR=10 PLAN=18|40 python rulecases.py OUT.jsonl GEN:SEED:I ...   (2 worker processes)
Per case: the truth, the found effects, the best single's name and parameters, the warnings that name a
friction law or a replaced effect."""
import json, os, sys
from multiprocessing import Pool

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis.engine import diagnose

DUR = float(os.environ.get("DUR", 10.0))
PLAN = int(os.environ.get("PLAN", 18))


def one(spec):
    gen, seed, i = spec.split(":"); seed, i = int(seed), int(i)
    names = B.case_plan(PLAN, seed)[i]
    log, *_ = B.make_case(i, seed, names, DUR, gen)
    rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    best = rep.effects[0] if rep.effects else None
    return dict(case=spec, plan=PLAN, true=list(names), found=list(rep.found), correct=set(rep.found) == set(names),
                best=None if best is None else dict(name=best.name, params=best.params, error_after=best.error_after),
                rules=[w for w in rep.warnings if " replaced by " in w])


if __name__ == "__main__":
    with Pool(2) as pool, open(sys.argv[1], "a") as fh:
        for r in pool.imap_unordered(one, sys.argv[2:]):
            fh.write(json.dumps(r) + "\n"); fh.flush()
            print(r["case"], r["true"], "->", r["found"], r["rules"][:1], file=sys.stderr, flush=True)
