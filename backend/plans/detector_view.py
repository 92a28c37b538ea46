"""Run a single-detector plan step against one of several detectors (issue 13).

The localization and point plans (backend/plans/localize.py, point.py) were written for one
detector: they wait for "entry"/"exit" and read every PSD reading they are given. With N
detectors on the floor, ``for_detector(plan, i)`` makes them see detector i only: each
``WaitFor`` it yields is tagged ``detector=i`` (only that detector's beam events end it;
CONTRACT13: both executors honour the field), and each ``Arrivals`` answer is filtered to
detector i's events and readings before the plan sees it. ``sink`` (a list) receives every PSD
reading of every detector that arrived meanwhile, so a caller cycling between detectors loses
none of the others' readings in flight.
"""

from __future__ import annotations

from dataclasses import fields, replace

from backend.plans import messages as m

_WAITFOR_HAS_DETECTOR = any(f.name == "detector" for f in fields(m.WaitFor))


def detector_of(record) -> int:
    """The detector a beam event or PSD reading came from (records without the tag: 0)."""
    return getattr(record, "detector", 0) or 0


def only(arrivals: m.Arrivals, index: int) -> m.Arrivals:
    """The answer as a single-detector plan for detector ``index`` should see it."""
    matched = arrivals.matched
    if matched is not None and getattr(matched, "kind", "") in ("entry", "exit") and detector_of(matched) != index:
        matched = None
    return m.Arrivals(t_s=arrivals.t_s, telemetry=arrivals.telemetry, notices=arrivals.notices,
                      events=[e for e in arrivals.events if detector_of(e) == index],
                      readings=[r for r in arrivals.readings if detector_of(r) == index], matched=matched)


def tag(msg, index: int):
    if isinstance(msg, m.WaitFor) and _WAITFOR_HAS_DETECTOR:
        return replace(msg, detector=index)
    return msg


def for_detector(plan, index: int, sink: list | None = None):
    """Pass ``plan`` through for detector ``index`` (module docstring); returns its value. An
    exception thrown in (Cancelled) is forwarded so the sub-plan's clean-up runs."""

    def incoming(answer):
        if isinstance(answer, m.Arrivals):
            if sink is not None:
                sink.extend(answer.readings)
            return only(answer, index)
        return answer

    return (yield from m.relay(plan, lambda msg: tag(msg, index), incoming))
