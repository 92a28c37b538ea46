#!/bin/bash
# run CL (seventeenth session): the final code 7a73ce8 (run CK's code + motor_diagnose._level_and_slope) on fresh
# seeds bench 3220-3222 and gear 3320-3322, the CLI's default 40 cases a seed, 10 s
for x in "bench 3220" "gear 3320"; do
  TAG=cl DUR=10 CASES=40 bash /work/main/docs/runs/s17/runbench.sh /work/wt_cl $x
done
touch /work/runs/s17/cl_all.done
