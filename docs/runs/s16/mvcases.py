"""The eq 4.16 own-term objection on named cases (issue 12, sixteenth session).

usage: CODE=dir DUR=10 python mvcases.py OUT.jsonl GEN:SEED:I ...   (2 worker processes)
Diagnoses benchmark.make_case (18-case plans, DUR s) as diagnose-benchmark does and writes per case: the
true effects and the viscous scale, the found effects, the warning of a pair kept out by the own-term
objection (a viscous increase beside a Stribeck curve): its further shrink and t; the fitted (Stribeck,
viscous) pair; the warning of motor_diagnose._level_without_breakaway when it fired; the warnings of an effect
dropped (e.g. a friction lead beside the detent, motor_diagnose._friction_beside_detent)."""
import json, os, re, sys
from multiprocessing import Pool

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis.engine import diagnose

DUR = float(os.environ.get("DUR", 10.0))
PAT = re.compile(r"viscous_mismatch beside stribeck_friction shrinks the held-out error by a further (\d+)% "
                 r"\(t = ([-\d.]+)\) but is not reported: a viscous increase \(scale ([\d.]+)\)")


def one(spec):
    gen, seed, i = spec.split(":"); seed, i = int(seed), int(i)
    names = B.case_plan(18, seed)[i]
    log, eff, *_ = B.make_case(i, seed, names, DUR, gen)
    rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    m = next((PAT.search(w) for w in rep.warnings if PAT.search(w)), None)
    vm = eff.get("viscous_mismatch", {})
    sv = [p for p in rep.pairs if set(p.names) == {"stribeck_friction", "viscous_mismatch"}]
    return dict(case=spec, true=list(names), found=list(rep.found), correct=set(rep.found) == set(names),
                true_scale=vm.get("scale", vm.get("factor")),
                own_term=None if m is None else dict(further=int(m.group(1)) / 100, t=float(m.group(2)),
                                                     scale=float(m.group(3))),
                sv_pair=None if not sv else dict(names=list(sv[0].names), error_after=sv[0].error_after,
                                                 t=sv[0].significance,
                                                 scale=sv[0].params.get("viscous_mismatch", {}).get("scale")),
                level_rule=next((w for w in rep.warnings if "no breakaway's shape" in w), None),
                dropped=[w for w in rep.warnings if " dropped: " in w],
                best_single=rep.effects[0].name if rep.effects else None,
                best_error=rep.effects[0].error_after if rep.effects else None)


if __name__ == "__main__":
    with Pool(2) as pool, open(sys.argv[1], "a") as fh:
        for r in pool.imap_unordered(one, sys.argv[2:]):
            fh.write(json.dumps(r) + "\n"); fh.flush()
            print(r["case"], r["true"], "->", r["found"], "own_term", r["own_term"], file=sys.stderr, flush=True)
