"""The friction law in pairs, on named cases (issue 12, seventeenth session).

usage: CODE=dir DUR=10 PLAN=40 python lawcases.py OUT.jsonl GEN:SEED:I ...   (2 worker processes)
Diagnoses benchmark.make_case (PLAN-case plans, DUR s) as diagnose-benchmark does and writes per case: the truth
(with the friction's parameters), the found effects, every pair (names, held-out error, t, the parsimony-penalised
error, the friction law's fitted parameters), the best singles, and the warnings that name a friction law."""
import json, os, sys
from multiprocessing import Pool

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis.engine import diagnose
from backend.analysis.diagnosis.ranking import pair_penalty

DUR = float(os.environ.get("DUR", 10.0))
PLAN = int(os.environ.get("PLAN", 40))
LAWS = ("coulomb_friction", "stribeck_friction")


def one(spec):
    gen, seed, i = spec.split(":"); seed, i = int(seed), int(i)
    names = B.case_plan(PLAN, seed)[i]
    log, eff, *_ = B.make_case(i, seed, names, DUR, gen)
    rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    law = lambda params: {n: {k: round(v, 7) if isinstance(v, float) else v for k, v in params[n].items()}
                          for n in LAWS if n in params}
    return dict(case=spec, true=list(names), true_params={k: v for k, v in eff.items() if k != "drive_off_nominal"},
                found=list(rep.found), correct=set(rep.found) == set(names),
                pairs=[dict(names=list(p.names), error_after=p.error_after, t=p.significance,
                            penalised=pair_penalty(p), law=law(p.params)) for p in rep.pairs],
                singles=[(e.name, e.error_after) for e in rep.effects[:5]],
                warnings=[w for w in rep.warnings if any(s in w for s in ("stribeck", "coulomb", "Stribeck",
                                                                           "Coulomb", "breakaway"))])


if __name__ == "__main__":
    with Pool(2) as pool, open(sys.argv[1], "a") as fh:
        for r in pool.imap_unordered(one, sys.argv[2:]):
            fh.write(json.dumps(r) + "\n"); fh.flush()
            print(r["case"], r["true"], "->", r["found"], file=sys.stderr, flush=True)
