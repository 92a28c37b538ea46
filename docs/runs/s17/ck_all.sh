#!/bin/bash
# run CK (seventeenth session): fresh seeds, the CLI's default 40 cases a seed, 10 s, code c41761a (= d992d31's tree)
# primary (decided before the run): bench 3200-3202 and gear 3300-3302; replicate: bench 3210-3212, gear 3310-3312
for x in "bench 3200" "gear 3300" "bench 3210" "gear 3310"; do
  TAG=ck DUR=10 CASES=40 bash /work/main/docs/runs/s17/runbench.sh /work/wt_ck $x
done
touch /work/runs/s17/ck_all.done
