"""Do the per-seed pair misses of some diagnose-benchmark runs scatter as one binomial rate would? (issue 12,
seventeenth session). usage: python dispersion.py RUN.json ...  -> misses per seed, pooled rate, the chi-square of
the per-seed counts against Binomial(n, pooled rate) and its p-value."""
import json, sys

import numpy as np
from scipy.stats import chi2

miss, n = [], []
for path in sys.argv[1:]:
    for s in json.load(open(path))["per_seed"]:
        pb = s["pair_both_found"]
        miss.append(pb["n"] - pb["k"]); n.append(pb["n"])
miss, n = np.array(miss), np.array(n)
p = miss.sum() / n.sum()
stat = float((((miss - n * p) ** 2) / (n * p * (1 - p))).sum())
print("misses per seed", miss.tolist(), f"pooled miss rate {p:.3f}", f"chi2 {stat:.1f} on {len(miss) - 1} dof",
      f"p = {1 - chi2.cdf(stat, len(miss) - 1):.2f}")
