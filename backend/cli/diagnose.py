"""``laseralign diagnose RUN1.csv [RUN2.csv ...] --model MODEL.json [--validate V1.csv [V2.csv ...]] [--json]
[--out DIR]`` and
``laseralign diagnose-benchmark --cases N --seed S [--json]``. Progress goes to stderr; ``--json``
prints one clean JSON document on stdout."""

from __future__ import annotations

from backend.cli.common import add_output_flags, progress


def _diagnose(args) -> int:
    from backend.analysis.diagnosis import diagnose

    rep = diagnose(args.log, args.model, args.validate or None, out_dir=args.out, horizon=args.horizon,
                   block_s=args.block_s, progress=progress(args))
    if args.out:
        from pathlib import Path

        Path(args.out, "diagnosis.json").write_text(rep.model_dump_json(indent=2))
    if args.json:
        print(rep.model_dump_json(indent=2))
        return 0
    print(f"metric: {rep.metric} (held out: {rep.split.kind}, {rep.split.n_score} samples)")
    print(f"gap: {rep.gap.summary}")
    print(f"found: {' + '.join(rep.found) or 'nothing'}  ({'explained' if rep.explained else 'NOT explained'})"
          + (f", test-block shrink {rep.shrink_test:.3f}" if rep.shrink_test is not None else ""))
    if rep.drive_refit:
        print("drive refit: " + ", ".join(f"{k} {v:.4g}" for k, v in rep.drive_refit.items()))
    for n in rep.not_identified:
        print(f"not identified: {n}")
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

    seeds = tuple(args.seeds if args.seed is None else [args.seed])
    rep = run_benchmark(cases=args.cases, seeds=seeds, workers=args.workers, cluster=args.cluster,
                        duration_s=args.duration_s, generator=args.generator, progress=progress(args))
    if args.json:
        print(rep.model_dump_json(indent=2))
        return 0
    print(f"generator: {rep.generator}; split: {rep.split}")
    for s in [*rep.per_seed, rep.pooled]:
        tag = f"seed {s.seed}" if s.seed is not None else "pooled"
        print(f"{tag:>8}: " + "; ".join(
            f"{lab} {r.k}/{r.n} = {r.rate:.3f} [{r.lo:.2f}, {r.hi:.2f}]" for lab, r in
            (("single top-1", s.single_top1), ("pairs both found", s.pair_both_found),
             ("singles without a spurious effect", s.single_no_spurious)))
            + f"; median test shrink {s.median_test_shrink:.3f}"
            + (f" (pairs whose reading resolves them: {r.k}/{r.n} = {r.rate:.3f})"
               if (r := s.pair_both_found_resolvable) is not None and r.n < s.pair_both_found.n else ""))
    for true, row in rep.confusion.items():
        print(f"  {true:24s} -> {row}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("diagnose", help="sim-to-real gap diagnosis of a measured log")
    p.add_argument("log", nargs="+", help="measured log(s): one file per run (CSV with header, or a JSON trace "
                   "of a job); runs are fitted together, no filter or block crosses their boundaries")
    p.add_argument("--model", required=True, help="nominal model file (JSON)")
    p.add_argument("--validate", nargs="+", default=None, help="separate validation log(s) to score on")
    p.add_argument("--out", default=None, help="directory for PNG plots and diagnosis.json")
    p.add_argument("--horizon", type=int, default=50, help="prediction horizon in samples (dc_motor_gear)")
    p.add_argument("--block-s", type=float, default=None, help="length of the alternating held-out blocks")
    add_output_flags(p)
    p.set_defaults(func=_diagnose)
    b = sub.add_parser("diagnose-benchmark", help="blind check of the diagnosis on simulated logs")
    b.add_argument("--cases", type=int, default=40, help="cases per seed")
    b.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102], help="seeds (each scored on its own)")
    b.add_argument("--seed", type=int, default=None, help="one seed only (instead of --seeds)")
    b.add_argument("--duration-s", type=float, default=10.0, help="length of each generated log")
    b.add_argument("--generator", choices=("bench", "gear"), default="bench",
                   help="log source: bench_plant (default) or gear_plant (a second independent plant: compliant "
                   "gear, another integrator and effect forms)")
    b.add_argument("--workers", type=int, default=None, help="local processes (default: every core)")
    b.add_argument("--cluster", default=None, help="Dask scheduler address, e.g. tcp://10.0.0.5:8786")
    add_output_flags(b)
    b.set_defaults(func=_benchmark)
    from backend.cli import diagnose_batch

    diagnose_batch.register(sub)
