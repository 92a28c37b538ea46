#!/bin/bash
# run CM (seventeenth session): the final code (run CL's + the light-headed play beside a delay objected as a lag)
# on fresh seeds bench 3400-3402 and gear 3500-3502, the CLI's default 40 cases a seed, 10 s
for x in "bench 3400" "gear 3500"; do
  TAG=cm DUR=10 CASES=40 bash /work/main/docs/runs/s17/runbench.sh /work/wt_cmr $x
done
touch /work/runs/s17/cm_all.done
