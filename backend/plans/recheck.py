"""The re-check plan after a device reboot (issue 10 item 4; bluesky's pre-plan on resume).

The job runner runs it, before the resumed job plan, when the executor reports that a device came
back with a new session (new boot id, or its numbering restarted) and has restored the controller
settings and re-homed. It measures again the last point already measured and compares: the
bearing (the pose, in the head-angle frame) and the height (the laser plane) must agree with the
stored values within the job's quality gate. The outcome goes into the job's result
(``reboot_checks``); a disagreement also sets ``reboot_check_failed`` in words.

Minimal version by i10b; the pose re-registration on a disagreement belongs with the rough-setup
work (plans/jobs.py) and may replace this module.
"""

from __future__ import annotations

from api_schema.jobs import JobPublic, PointPublic
from backend.plans import messages as m
from backend.plans.jobs import _localize_config, _prior_pose, _register, point_procedure

BEARING_TOLERANCE_MM = 5.0  # a bearing change that moves the beam by more than this at the point disagrees


def reboot_recheck(job: JobPublic, points: list[PointPublic]):
    measured = [p for p in points if p.state == "measured" and p.height_mm is not None]
    if not measured:
        return None
    ref = max(measured, key=lambda p: p.sequence or 0)
    spec, cfg = job.spec, _localize_config(job.spec)
    located = [(p.x_mm, p.y_mm, p.distance_m, p.bearing_rad) for p in measured if p.distance_m is not None]
    pose = _register(located, spec, _prior_pose(spec))
    label = ref.label or ref.index + 1
    yield m.AskOperator(ref.index, ref.x_mm, ref.y_mm,
                        f"The device rebooted: place the detector back at {label} (x {ref.x_mm:.0f} mm, "
                        f"y {ref.y_mm:.0f} mm) to check the pose and the laser height")
    yield m.Checkpoint()
    values, _readings, status, _attempts, _log, _t0, reason = yield from point_procedure(ref, pose, spec, cfg)
    check: dict = {"point_index": ref.index, "status": status}
    if status != "measured":
        check.update(agrees=False, reason=f"the check point was not measured: {reason}")
    else:
        dh = values["height_mm"] - ref.height_mm
        db = (values["bearing_rad"] - ref.bearing_rad) if ref.bearing_rad is not None else 0.0
        offset_mm = abs(db) * (ref.distance_m or 0.0) * 1000.0
        agrees = abs(dh) <= spec.quality.max_spread_mm * 3 and offset_mm <= BEARING_TOLERANCE_MM
        check.update(agrees=agrees, height_difference_mm=dh, bearing_difference_rad=db)
        if not agrees:
            check["reason"] = (f"after the reboot point {label} reads {dh:+.3f} mm in height and "
                               f"{db:+.5f} rad in bearing from its stored values (gate "
                               f"{3 * spec.quality.max_spread_mm:.3f} mm, {BEARING_TOLERANCE_MM:g} mm at the point)")
    checks = list((job.result or {}).get("reboot_checks", [])) + [check]
    update = {"reboot_checks": checks}
    if not check["agrees"]:
        update["reboot_check_failed"] = check["reason"]
    yield m.UpdateResult(update)
    return check
