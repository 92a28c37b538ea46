"""Null and true distributions of the cross-validated detent figures (kfold.py output): kfsum.py JSONL ..."""
import json
import sys

rows = [json.loads(line) for f in sys.argv[1:] for line in open(f)]
lo, hi = 0.5, 2.0


def best(kf, smin=0.0):
    ok = [r for r in kf if lo <= r["beta"] <= hi and r["share"] >= smin]
    return max(ok, key=lambda r: r["t"]) if ok else None


print("null (no cogging): top 12 by share of the best-t p with beta in range")
null = [(best(d["kf"]), d) for d in rows if d["true_p"] is None]
null = [(b, d) for b, d in null if b]
for b, d in sorted(null, key=lambda x: -x[0]["share"])[:12]:
    print(f"  {d['gen']} {d['seed']}/{d['i']} {'+'.join(d['names'])}: p {b['p']} beta {b['beta']:.2f} t {b['t']:.1f} "
          f"share {b['share']:.3f} (cur {d['cur']})")
print("null: top 8 by t")
for b, d in sorted(null, key=lambda x: -x[0]["t"])[:8]:
    print(f"  {d['gen']} {d['seed']}/{d['i']} {'+'.join(d['names'])}: p {b['p']} beta {b['beta']:.2f} t {b['t']:.1f} "
          f"share {b['share']:.3f} (cur {d['cur']})")
print("cogging cases:")
for d in rows:
    if d["true_p"] is None:
        continue
    b = best(d["kf"])
    at = next((r for r in d["kf"] if r["p"] == d["true_p"]), None)
    f = lambda r: "-" if r is None else f"p {r['p']} beta {r['beta']:.2f} t {r['t']:.1f} share {r['share']:.3f}"
    print(f"  {d['gen']} {d['seed']}/{d['i']} {'+'.join(d['names'])} true p {d['true_p']} cur {d['cur']} {d['cur_p']}"
          f" | best {f(b)} | at true {f(at)}")
