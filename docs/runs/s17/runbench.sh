#!/bin/bash
# usage: runbench.sh CODE_DIR GEN S  -> /work/runs/s17/<TAG>_<GEN>_<S>.json (+ .err progress)
# the README's command at the CLI's default 40 cases a seed; DUR (s) default 10, CASES default 40
code=$1; gen=$2; s=$3; tag=${TAG:-ck}; dur=${DUR:-10}; cases=${CASES:-40}
cd "$code" && PYTHONPATH="$code" /work/main/.venv/bin/python -m backend.cli diagnose-benchmark --cases $cases --seeds $s $((s+1)) $((s+2)) \
  --duration-s $dur --generator $gen --workers 2 --json > /work/runs/s17/${tag}_${gen}_$s.json 2> /work/runs/s17/${tag}_${gen}_$s.err
echo "rc=$?" >> /work/runs/s17/${tag}_${gen}_$s.err
