"""The re-check after a device restart (issue 10 item 4, the grid job's side).

A transmitter that comes back with a new session has lost its state: its head angle may be
counted from another zero and its laser plane may stand at another height. The runner (which
sees the new session) throws ``RecheckPose(reason)`` into the job's plan in reply to a device
message or a checkpoint; the grid plan drops the point it was measuring (nothing of it was
stored), runs ``reboot_check`` and then measures that point again from its start.

``reboot_check`` asks for the detector back at one point already measured, measures it (its
window from the present pose, widened if it misses) and compares with the stored reading:

* bearing: |beta_new - beta_old| L <= ``POSITION_GATE_MM`` (the head-angle zero is the same);
* height: |h_new - h_old| <= 3 x the quality gate's spread (the laser plane is where it was).

If they agree the job goes on with the registered pose. If the bearing disagrees the pose is
registered again from this point on (the tracker restarts from the present estimate with the
entry's tolerances, the re-checked point its first located point). If the height disagrees the
job says so (``result.reboot_checks[*].laser_height_change_mm``): heights after the restart are
offset by that much. The result is stored at once (UpdateResult), so a later restart keeps it.
"""

from __future__ import annotations

import math

from api_schema.jobs import JobCreate, JobPublic, PointPublic
from backend.localization.geometry import wrap_rad
from backend.localization.setup import PoseTracker
from backend.plans import messages as m
from backend.plans.localize import LocalizeConfig
from backend.plans.point import point_procedure

POSITION_GATE_MM = 1.0  # the detector back on its marked point: the beam within 1 mm of where it was


class RecheckPose(Exception):  # noqa: N818 - a condition the runner raises into the plan, like Cancelled
    """Thrown into a running grid plan by the runner when a device came back with a new session
    (rebooted): the plan re-checks the pose and the laser height before it goes on."""


def reference_point(points: list[PointPublic], measured: dict[int, dict]) -> PointPublic | None:
    """The point to re-measure: the first one measured (the drift reference), else any."""
    for p in points:
        if p.index in measured and measured[p.index].get("height_mm") is not None:
            return p
    return None


def reboot_check(ref: PointPublic, stored: dict, tracker: PoseTracker, spec: JobCreate, cfg: LocalizeConfig,
                 checks: list, reason: str, measured_points: tuple = ()):
    """Re-measure ``ref`` (stored values ``stored``) and compare; re-register on disagreement.
    Appends one record to ``checks`` and stores it; returns it."""
    label = ref.label or ref.index + 1
    yield m.AskOperator(ref.index, ref.x_mm, ref.y_mm,
                        f"The transmitter restarted ({reason}). Place the detector back at {label} "
                        f"(x {ref.x_mm:.0f} mm, y {ref.y_mm:.0f} mm) to check the pose and the laser height")
    yield m.Checkpoint()
    out = yield from point_procedure(ref, tracker, spec, cfg, fast_path=False)  # a check measures its distance
    record = {"point_index": ref.index, "reason": reason, "measured": out.status == "measured", "status": out.status,
              "after_sequence": max([p.get("sequence") or 0 for p in measured_points], default=0)}
    if out.status != "measured":
        record.update(agrees=False, re_registered=True, detail=f"{out.failure_reason}: {out.detail}")
        tracker.reset()
    else:
        v = out.values
        distance_m = v["distance_m"]
        d_bearing = float(wrap_rad(v["bearing_rad"] - stored["bearing_rad"]))
        d_height = v["height_mm"] - stored["height_mm"]
        bearing_ok = abs(d_bearing) * 1000.0 * distance_m <= POSITION_GATE_MM
        height_ok = abs(d_height) <= 3.0 * spec.quality.max_spread_mm
        record.update(agrees=bearing_ok and height_ok, bearing_change_rad=d_bearing,
                      beam_shift_mm=abs(d_bearing) * 1000.0 * distance_m, laser_height_change_mm=d_height,
                      re_registered=not bearing_ok)
        record.update(located={"x_mm": ref.x_mm, "y_mm": ref.y_mm, "distance_m": distance_m,
                               "bearing_rad": v["bearing_rad"]})
        if not bearing_ok:
            tracker.reset()
            tracker.add(ref.x_mm, ref.y_mm, distance_m, v["bearing_rad"])
        if not height_ok:
            record["detail"] = (f"laser plane moved by {d_height:+.3f} mm at the restart: heights measured after it "
                                "are offset by that much")
    record = {k: (None if isinstance(x, float) and not math.isfinite(x) else x) for k, x in record.items()}
    checks.append(record)
    update = {"reboot_checks": checks}
    if not record.get("agrees"):
        update["reboot_check_failed"] = record.get("detail") or "the pose changed at the restart: registered again"
    yield m.UpdateResult(update)
    return record


def reboot_recheck(job: JobPublic, points: list[PointPublic]):
    """The runner's re-check plan (``recheck_factory``), run before the resumed job plan when a
    device came back with a new session: ``reboot_check`` on the last point measured. The resumed
    grid plan reads ``result.reboot_checks``: after a re-registration it registers the pose only
    from the re-checked point and the points measured after it (plans/jobs.py)."""
    from backend.plans.jobs import _localize_config, tracker_for  # jobs imports this module

    measured = [p for p in points if p.state == "measured" and p.height_mm is not None]
    if not measured:
        return None
    ref = max(measured, key=lambda p: p.sequence or 0)
    tracker = tracker_for(job.spec)
    for p in measured:
        if p.distance_m is not None and p.bearing_rad is not None:
            tracker.add(p.x_mm, p.y_mm, p.distance_m, p.bearing_rad)
    checks = list((job.result or {}).get("reboot_checks", []))
    return (yield from reboot_check(ref, ref.model_dump(), tracker, job.spec, _localize_config(job.spec), checks,
                                    "device rebooted", tuple(p.model_dump() for p in measured)))
