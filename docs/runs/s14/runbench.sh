#!/bin/bash
# usage: runbench.sh CODE_DIR GEN S  -> /work/runs/s14/<TAG>_<GEN>_<S>.json (+ .err progress); DUR (s) default 10
code=$1; gen=$2; s=$3; tag=${TAG:-cf}; dur=${DUR:-10}
cd "$code" && PYTHONPATH="$code" /work/main/.venv/bin/python -m backend.cli diagnose-benchmark --cases 18 --seeds $s $((s+1)) $((s+2)) \
  --duration-s $dur --generator $gen --workers 2 --json > /work/runs/s14/${tag}_${gen}_$s.json 2> /work/runs/s14/${tag}_${gen}_$s.err
echo "rc=$?" >> /work/runs/s14/${tag}_${gen}_$s.err
