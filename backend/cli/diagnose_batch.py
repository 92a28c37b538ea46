"""``laseralign diagnose-batch DIR --model MODEL.json [--workers N] [--cluster tcp://...] [--json]``:
every log (or run-set folder) in DIR diagnosed, with a summary table. Progress on stderr."""

from __future__ import annotations

from backend.cli.common import add_output_flags, progress


def _batch(args) -> int:
    from backend.analysis.diagnosis.batch import diagnose_batch, summary_table

    rep = diagnose_batch(args.directory, args.model, workers=args.workers, cluster=args.cluster,
                         keep_reports=not args.summary_only, progress=progress(args))
    if args.json:
        print(rep.model_dump_json(indent=2))
    else:
        print(summary_table(rep))
    return 0


def register(sub) -> None:
    p = sub.add_parser("diagnose-batch", help="diagnose every log (or run-set folder) of a directory")
    p.add_argument("directory", help="folder of logs (*.csv, *.json); a sub-folder is one run set")
    p.add_argument("--model", required=True, help="nominal model file (JSON) for every log")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: every core)")
    p.add_argument("--cluster", default=None, help="Dask scheduler address, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--summary-only", action="store_true", help="leave the full reports out of --json")
    add_output_flags(p)
    p.set_defaults(func=_batch)
