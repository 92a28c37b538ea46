"""CLI diagnose-benchmark JSON -> ab.py JSON lines (for md.py). usage: conv.py GEN FILE.json > out.jsonl"""
import json
import sys

gen, f = sys.argv[1], sys.argv[2]
rep = json.load(open(f))
for r in rep["results"]:
    print(json.dumps(dict(gen=gen, seed=r["seed"], i=r["index"], truth=r["true_effects"], found=r["found"],
                          shrink=r["shrink"], alt=None, err=r.get("error", ""))))
