"""Found / false alarms of detent_evidence per cutoff (cutoff.py output): cutsum.py JSONL ..."""
import json
import sys

for f in sys.argv[1:]:
    rows = [json.loads(line) for line in open(f)]
    cog = [r for r in rows if r["true_p"] is not None]
    null = [r for r in rows if r["true_p"] is None]
    tp = [r for r in cog if r["found"] == "yes"]
    fp = [r for r in null if r["found"] == "yes"]
    right_p = [r for r in tp if r["p"] == r["true_p"]]
    print(f"{f}: cogging found {len(tp)}/{len(cog)} (right p {len(right_p)}), false alarms {len(fp)}/{len(null)}")
    for r in fp:
        print(f"   FA {r['gen']} {r['seed']}/{r['i']} {'+'.join(r['names'])} p {r['p']} by {r['by']} t {r['t']}")
