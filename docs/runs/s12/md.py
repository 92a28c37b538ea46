"""Per-seed tables (Wilson 95 %) from ab.py JSON lines, under the current answers or the vs-rule.
usage: python md.py RULE FILES...   RULE: current | vs"""
import json
import math
import sys
from statistics import median

R_VS = 0.25
def wilson(k, n, z=1.96):
    if n == 0: return (0, 0, 0)
    p = k / n; d = 1 + z*z/n; c = (p + z*z/(2*n)) / d; h = z*math.sqrt(p*(1-p)/n + z*z/(4*n*n)) / d
    return p, max(0, c - h), min(1, c + h)
def answer(r, rule):
    if rule == "vs" and r.get("alt") and "stribeck_friction" in r["found"] and r["rec"]["vs"] > R_VS:
        return r["alt"]
    return r["found"]
rule = sys.argv[1]
rows = [json.loads(l) for f in sys.argv[2:] for l in open(f)]
keys = sorted({(r["gen"], r["seed"]) for r in rows})
tot = dict(s=0, k1=0, ns=0, p=0, kp=0); npass = 0; misses = []
print("| source, seed | single top-1 | pairs both found | singles without a spurious effect | median test-block shrink | all three |")
print("| --- | --- | --- | --- | --- | --- |")
for g, s in keys:
    rs = [r for r in rows if (r["gen"], r["seed"]) == (g, s)]
    k1 = ns = kp = n1 = n2 = 0
    for r in rs:
        f = answer(r, rule); t = r["truth"]
        if len(t) == 1:
            n1 += 1; ok = (f[0] if f else "nothing") == t[0]; k1 += ok; sp = set(f) - set(t); ns += not sp
            if not ok or sp: misses.append(f"{g} {s}/{r['i']} {'+'.join(t)} -> {'+'.join(f) or 'nothing'}")
        else:
            n2 += 1; ok = set(t) <= set(f); kp += ok
            if not ok: misses.append(f"{g} {s}/{r['i']} {'+'.join(t)} -> {'+'.join(f) or 'nothing'}")
    a, b, c = wilson(k1, n1), wilson(kp, n2), wilson(ns, n1)
    good = a[0] >= 0.9 and b[0] >= 0.75 and c[0] >= 0.9; npass += good
    fmt = lambda k, n, w: f"{k}/{n} = {w[0]:.2f} [{w[1]:.2f}, {w[2]:.2f}]"
    B = lambda x, ok: x if ok else f"**{x}**"
    name = "bench_plant" if g == "bench" else "gear_plant"
    print(f"| {name} {s} | {B(fmt(k1,n1,a), a[0]>=0.9)} | {B(fmt(kp,n2,b), b[0]>=0.75)} | {B(fmt(ns,n1,c), c[0]>=0.9)} | "
          f"{median([r.get('shrink', 0.0) for r in rs]):.3f} | {'yes' if good else 'no'} |")
    tot["s"] += n1; tot["k1"] += k1; tot["ns"] += ns; tot["p"] += n2; tot["kp"] += kp
w = lambda k, n: "%d/%d = %.2f [%.2f, %.2f]" % ((k, n) + wilson(k, n))
print(f"\npooled: top-1 {w(tot['k1'], tot['s'])}; pairs {w(tot['kp'], tot['p'])}; no spurious {w(tot['ns'], tot['s'])}; "
      f"all three on {npass} of {len(keys)} seeds; {len(rows)} cases")
print("misses / spurious:", "; ".join(misses))
