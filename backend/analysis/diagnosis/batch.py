"""``diagnose-batch DIR --model MODEL.json``: every log in a folder (a CSV or JSON file), or
every run set (a sub-folder whose files are the runs of one diagnosis), diagnosed with one model
file, with a summary table. A log that cannot be diagnosed gets a row with the reason: nothing
is lost. Engines as ``parallel.run_jobs`` (local cores or a Dask cluster): same answers."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from pathlib import Path

from api_schema.diagnosis import BatchItem, BatchReport

from .logio import read_model
from .parallel import run_jobs

LOG_SUFFIXES = (".csv", ".json")


def find_logs(directory: Path, model_path: Path | None = None) -> list[tuple[str, list[str]]]:
    """(name, run files) per log: the folder's own log files one by one, each sub-folder as one
    run set (its files in name order). The model file itself is skipped."""
    if not directory.is_dir():
        raise FileNotFoundError(f"not a directory: {directory}")
    skip = {model_path.resolve()} if model_path is not None else set()
    items = []
    for p in sorted(directory.iterdir()):
        if p.is_file() and p.suffix.lower() in LOG_SUFFIXES and p.resolve() not in skip:
            items.append((p.name, [str(p)]))
        elif p.is_dir():
            runs = [str(q) for q in sorted(p.iterdir()) if q.is_file() and q.suffix.lower() in LOG_SUFFIXES]
            if runs:
                items.append((p.name + "/", runs))
    if not items:
        raise ValueError(f"{directory}: no log files (*.csv, *.json) and no run-set folders")
    return items


def batch_job(args) -> BatchItem:
    from .engine import diagnose

    name, runs, model_doc, keep_reports = args
    try:
        rep = diagnose(runs if len(runs) > 1 else runs[0], model_doc)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        return BatchItem(name=name, runs=runs, error=str(exc))
    best = rep.effects[0]
    after = best.error_after if rep.found else best.error_before
    for p in rep.pairs:
        if list(p.names) == rep.found[:2]:
            after = p.error_after
    return BatchItem(name=name, runs=runs, found=rep.found, explained=rep.explained,
                     error_before=best.error_before, error_after=after, shrink_test=rep.shrink_test,
                     warnings=len(rep.warnings), report=rep if keep_reports else None)


def diagnose_batch(directory: str | Path, model: str | Path, *, workers: int | None = None, cluster=None,
                   keep_reports: bool = True, progress: Callable[[str], None] = lambda s: None) -> BatchReport:
    directory, model = Path(directory), Path(model)
    doc = read_model(model).model_dump(exclude_none=True)
    logs = find_logs(directory, model)
    jobs = [(name, runs, doc, keep_reports) for name, runs in logs]
    done = [0]

    def tell(i, item):
        done[0] += 1
        progress(f"diagnose-batch: {done[0]}/{len(jobs)} {item.name}: "
                 f"{item.error or ('+'.join(item.found) or 'nothing found')}")

    items = run_jobs(batch_job, jobs, workers=workers, cluster=cluster, on_result=tell)
    found = Counter(n for it in items for n in it.found)
    summary = {"logs": len(items), "diagnosed": sum(it.error is None for it in items),
               "failed": sum(it.error is not None for it in items),
               "explained": sum(bool(it.explained) for it in items),
               "nothing_found": sum(it.error is None and not it.found for it in items),
               **{f"found_{k}": v for k, v in sorted(found.items())}}
    return BatchReport(directory=str(directory), model=str(model), items=items, summary=summary)


def summary_table(rep: BatchReport) -> str:
    rows = [("log", "found", "explained", "error before -> after", "test shrink", "warnings")]
    for it in rep.items:
        if it.error:
            rows.append((it.name, f"ERROR: {it.error[:70]}", "", "", "", ""))
            continue
        rows.append((it.name, " + ".join(it.found) or "nothing", "yes" if it.explained else "no",
                     f"{it.error_before:.4g} -> {it.error_after:.4g}",
                     "" if it.shrink_test is None else f"{it.shrink_test:.3f}", str(it.warnings)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append(", ".join(f"{k} {v}" for k, v in rep.summary.items()))
    return "\n".join(lines)
