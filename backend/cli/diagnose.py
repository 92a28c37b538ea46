"""``laseralign diagnose LOG.csv --model MODEL.json [--validate LOG2.csv] [--json] [--out DIR]`` and
``laseralign diagnose-benchmark --cases N --seed S [--json]``. Progress goes to stderr; ``--json``
prints one clean JSON document on stdout."""

from __future__ import annotations

from backend.cli.common import add_output_flags, progress


def _diagnose(args) -> int:
    from backend.analysis.diagnosis import diagnose

    rep = diagnose(args.log, args.model, args.validate, out_dir=args.out, horizon=args.horizon,
                   block_s=args.block_s, progress=progress(args))
    if args.out:
        from pathlib import Path

        Path(args.out, "diagnosis.json").write_text(rep.model_dump_json(indent=2))
    if args.json:
        print(rep.model_dump_json(indent=2))
        return 0
    print(f"metric: {rep.metric} (held out: {rep.split.kind}, {rep.split.n_score} samples)")
    print(f"gap: {rep.gap.summary}")
    print(f"found: {' + '.join(rep.found)}  ({'explained' if rep.explained else 'NOT explained'})")
    for e in rep.effects:
        print(f"  {e.name:24s} error {e.error_before:.4g} -> {e.error_after:.4g}  shrink {e.shrink:+.3f}")
    for w in rep.warnings:
        print(f"warning: {w}")
    for a in rep.advice:
        print(f"advice ({' vs '.join(a.effects)}): {a.experiment}")
    if rep.unexplained:
        print(rep.unexplained)
    return 0


def _benchmark(args) -> int:
    from backend.analysis.diagnosis.benchmark import run_benchmark

    rep = run_benchmark(cases=args.cases, seed=args.seed, workers=args.workers, progress=progress(args))
    if args.json:
        print(rep.model_dump_json(indent=2))
        return 0
    print(f"single-effect top-1 accuracy: {rep.single_top1_accuracy:.3f} ({rep.single_cases} cases)")
    print(f"pairs both found: {rep.pair_both_found_rate:.3f} ({rep.pair_cases} cases)")
    print(f"median held-out shrink: {rep.median_shrink:.3f}")
    for true, row in rep.confusion.items():
        print(f"  {true:24s} -> {row}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("diagnose", help="sim-to-real gap diagnosis of a measured log")
    p.add_argument("log", help="measured log (CSV with header, or a JSON trace of a job)")
    p.add_argument("--model", required=True, help="nominal model file (JSON)")
    p.add_argument("--validate", default=None, help="separate validation log to score on")
    p.add_argument("--out", default=None, help="directory for PNG plots and diagnosis.json")
    p.add_argument("--horizon", type=int, default=50, help="prediction horizon in samples (dc_motor_gear)")
    p.add_argument("--block-s", type=float, default=None, help="length of the alternating held-out blocks")
    add_output_flags(p)
    p.set_defaults(func=_diagnose)
    b = sub.add_parser("diagnose-benchmark", help="blind check of the diagnosis on simulated logs")
    b.add_argument("--cases", type=int, default=40)
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--workers", type=int, default=2)
    add_output_flags(b)
    b.set_defaults(func=_benchmark)
