"""The honest final state of a job whose plan ran to its end (issue 10 item 2), from its points:

* ``completed``: every point measured;
* ``incomplete``: some measured, some failed;
* ``failed``: none measured (a job that could not run at all fails in the runner, with the error).

``error`` (None when completed) and ``result.summary`` say it in words an operator understands,
with each failed point's label and reason ("not found in window", "beam blocked", "quality gate",
"device lost", ...).
"""

from __future__ import annotations

from collections import Counter

from api_schema.jobs import PointPublic


def final_state(points: list[PointPublic]) -> tuple[str, str | None, str]:
    """(state, error, summary) of a job whose plan returned."""
    total = len(points)
    measured = [p for p in points if p.state == "measured"]
    failed = [p for p in points if p.state != "measured"]
    if not failed:
        return "completed", None, f"all {total} point{'s' if total != 1 else ''} measured"
    reasons = Counter(p.failure_reason or ("not measured" if p.state == "pending" else "failed") for p in failed)
    by_reason = ", ".join(f"{n} {reason}" for reason, n in reasons.most_common())
    labels = ", ".join(f"{p.label or p.index + 1} ({p.failure_reason or p.state})" for p in failed[:10])
    more = f" and {len(failed) - 10} more" if len(failed) > 10 else ""
    if measured:
        text = f"{len(measured)} of {total} points measured; {len(failed)} failed ({by_reason}): {labels}{more}"
        return "incomplete", text, text
    text = f"no point measured: {'the' if total == 1 else 'all'} {total} failed ({by_reason}): {labels}{more}"
    return "failed", text, text
