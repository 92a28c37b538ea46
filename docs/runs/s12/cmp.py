import glob
import json
import sys

a = {(r["gen"], r["seed"], r["i"]): r for f in glob.glob(sys.argv[1] + "/*.jsonl") for l in open(f) for r in [json.loads(l)]}
b = {(r["gen"], r["seed"], r["i"]): r for f in glob.glob(sys.argv[2] + "/*.jsonl") for l in open(f) for r in [json.loads(l)]}
def good(r):
    t, f = r["truth"], r["found"]
    if len(t) == 1: return (f[0] if f else "nothing") == t[0] and not (set(f) - set(t))
    return set(t) <= set(f)
gain = loss = same = 0
for k in sorted(set(a) & set(b)):
    ga, gb = good(a[k]), good(b[k])
    if a[k]["found"] != b[k]["found"]:
        print(f"{k[0]} {k[1]}/{k[2]} {'+'.join(a[k]['truth'])}: {'+'.join(a[k]['found']) or 'nothing'} -> {'+'.join(b[k]['found']) or 'nothing'} {'GAIN' if gb and not ga else 'LOSS' if ga and not gb else ''}")
    gain += gb and not ga; loss += ga and not gb
sa = [a[k].get("secs", 0) for k in set(a) & set(b)]; sb = [b[k].get("secs", 0) for k in set(a) & set(b)]
print(f"{len(set(a)&set(b))} common cases: gained {gain}, lost {loss}; diagnosis seconds {sum(sa):.0f} -> {sum(sb):.0f}")
