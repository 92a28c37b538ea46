"""``laseralign bench <what>``: speed and quality benchmarks, each against a baseline measured
in the same run. Progress goes to stderr; ``--json`` prints one clean JSON document."""

from __future__ import annotations

import json
import sys


def _progress(args):
    if args.quiet:
        return lambda s: None
    return lambda s: print(s, file=sys.stderr, flush=True)


def _emit(args, result: dict) -> int:
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k:>28}: {v:.4g}" if isinstance(v, float) else f"{k:>28}: {v}")
    return 0


def _sim(args) -> int:
    from backend.bench import sim

    return _emit(args, sim.run(seconds=args.seconds, repeats=args.repeats, batch_runs=args.batch_runs,
                               progress=_progress(args)))


def register(sub) -> None:
    p = sub.add_parser("bench", help="run a benchmark")
    bsub = p.add_subparsers(dest="what", required=True)
    s = bsub.add_parser("sim", help="simulator speed against python-control forced_response")
    s.add_argument("--seconds", type=float, default=10.0)
    s.add_argument("--repeats", type=int, default=5)
    s.add_argument("--batch-runs", type=int, default=64)
    s.add_argument("--json", action="store_true")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=_sim)
