"""Why the detent evidence did not find cogging: usage cogwhy.py GEN:SEED:I ..."""
import os
import sys

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import benchmark as B
from backend.analysis.diagnosis.engine import diagnose

for spec in sys.argv[1:]:
    gen, seed, i = spec.split(":"); seed, i = int(seed), int(i)
    names = B.case_plan(18, seed)[i]
    log, eff, *_ = B.make_case(i, seed, names, 6.0, gen)
    rep = diagnose(log, B.GENERATORS[gen].model_doc(), nested=True)
    c = rep.cogging
    print(f"{gen} {seed}/{i} {'+'.join(names)} -> {'+'.join(rep.found) or 'nothing'} | found={c.get('found')} "
          f"reason={c.get('reason', '')[:90]} share_fit={c.get('share_fit', float('nan')):.2f} share_choice={c.get('share_choice', float('nan')):.2f} "
          f"t={c.get('t', float('nan')):.1f} beta={c.get('beta', float('nan')):.2f} p={c.get('periods_per_rev')} true={eff.get('cogging_torque')}", flush=True)
