"""A current sensor offset read off the log where the true current is known to be zero (issue 12,
eighth session).

With no voltage at the terminals and the motor at rest, the armature current is zero whatever the
drive's parameters (L di/dt = v - R i - K_e w with v = 0 and w = 0: i decays to 0 within L/R, far
shorter than a sample), so the current read there is the sensor's offset plus its noise. The test
takes the samples whose command has been zero for the last ``HOLD_S`` (longer than any input delay
of the catalog's range, 2-12 ms) and whose motor speed has stayed within 3 x its noise at standstill
(``cogging.motor_speed``) over the same window, and reads the mean current with a
cluster-robust standard error over stretches of ``CLUSTER_S`` (the current noise may be coloured).
Unlike the short-horizon predictions, it does not weigh the offset against the angle's error, so
it holds beside a friction or a coarse encoder that dominates that error (benchmark 801/7: -22 mA
beside a Coulomb friction, reported as the friction alone; 782/13, beside a 64-count encoder, has
no rest at zero command and stays unread).

Found when |t| >= ``MIN_T`` over at least ``MIN_CLUSTERS`` stretches. Set on the tuning logs of
seeds 660-692 and 760-792 (`/work/notes/s8/offscr.py`): of the 195 logs without an offset that had
zero-command rests, |t| reached at most 4.4; the 24 with one had 14 to 383. Logs without a rest at
zero command (half of the benchmark's) are not read.

Where there is no such rest, the armature's own equation is read instead (``armature_evidence``,
ninth session): with L/R far below a sample (13 us on the benchmark's drives) and the command held
for ``HOLD_S``, longer than any input delay, i = (v_t - K_e w)/R + offset at every sample, whatever
the mechanics (friction, detents, play, a wrong inertia act on w, not on this equation). So the
current is regressed on [1, v, w] (R and K_e free, unlike the short-horizon fit that has them
within the model file's tolerance) with w the Savitzky-Golay motor speed, and again with the
terminal voltage of a dead zone, sgn(v) max(|v| - d, 0), d profiled (a dead zone's -d sgn(v)/R
reads as an offset in the first design when the command has one sign more often). The offset is
found when both designs give the same sign with |t| >= ``MIN_T``. Not read: a command of one sign
only (an offset and a dead zone are then one term, -d/R + offset), fewer than three held voltage
levels or a design without a distinct intercept (the speed tracking the voltage), a grid coarser
than ``ARMATURE_MAX_STEP_RAD`` at the motor (the derivative of a coarse reading is off by tens of
mA of back-EMF current: 661/2) and commands above ``ARMATURE_V_SHARE`` of the log's largest (a
saturation acts there). Screen with this module (`/work/notes/s9/offmod.py`, `offsum.py`) on the
tuning logs of runs N, O, P and M (bench 640-652, 660-672, 680-692, 800-812; gear 740-742,
760-772, 780-792, 900-912; 864 logs): of the 203 logs without an offset that it read, |t|
reached 5.7 (gear 740/1, a viscous error); of the 38 with one, 37 were found (|t| 11 to 185),
all within 2 mA; bench 662/3 (beside a dead zone) had 4.6. On runs R, S and T (648 logs, looked
at after those runs): 158 read without an offset, |t| at most 5.4; 23 of 25 with one found.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from .cogging import WINDOW, motor_speed
from .quant import quantization_evidence

HOLD_S = 0.02
CLUSTER_S = 0.05
MIN_T = 8.0
MIN_CLUSTERS = 5
ARMATURE_V_SHARE = 0.45
ARMATURE_MAX_STEP_RAD = 0.05
ARMATURE_MIN_SIDE = 20  # held samples of each sign of the command
ARMATURE_MIN_LEVELS = 3  # held voltage levels of >= 10 samples
ARMATURE_MIN_CLUSTERS = 8
ARMATURE_MIN_COND = 0.05  # smallest / largest singular value of the standardised design
DEADZONE_SHARES = np.concatenate([[0.0], np.geomspace(0.02, 0.9, 24)])  # d / the largest |v|


def _held(mask: np.ndarray, n_hold: int) -> np.ndarray:
    """True where ``mask`` held over the last ``n_hold`` samples (the sample itself included)."""
    c = np.concatenate([[0], np.cumsum(mask.astype(int))])
    k = np.arange(len(mask))
    lo = np.maximum(k + 1 - n_hold, 0)
    return (c[k + 1] - c[lo] == n_hold) & (k + 1 >= n_hold)


def robust_ols(x: np.ndarray, y: np.ndarray, cluster: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares y ~ x with the cluster-robust (sandwich) 1-sigma of each coefficient."""
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    r = y - x @ beta
    bread = np.linalg.pinv(x.T @ x)
    score = np.zeros((int(cluster.max()) + 1, x.shape[1]))
    np.add.at(score, cluster, x * r[:, None])
    cov = bread @ (score.T @ score) @ bread
    return beta, np.sqrt(np.clip(np.diag(cov), 1e-30, None))


def _conditioning(x: np.ndarray) -> float:
    sd = np.std(x, axis=0)
    xs = np.where(sd > 0, x / np.where(sd > 0, sd, 1.0), 1.0)
    sv = np.linalg.svd(xs, compute_uv=False)
    return float(sv[-1] / sv[0])


def offset_evidence(voltage_v: np.ndarray, current_a: np.ndarray, theta_rad: np.ndarray, dt_s: float,
                    gear_ratio: float, runs: list[tuple[int, int]],
                    grid: dict | None = None) -> dict[str, float | str]:
    """The offset read at rest with zero command (``rest_evidence``) where the log has such rests,
    else off the armature equation (``armature_evidence``); ``found_by`` says which. ``grid``: the
    reading's ``quantization_evidence`` when the caller has it (read here otherwise)."""
    rest = rest_evidence(voltage_v, current_a, theta_rad, dt_s, gear_ratio, runs)
    if "reason" not in rest:
        return {**rest, "found_by": "rest"}
    arm = armature_evidence(voltage_v, current_a, theta_rad, dt_s, gear_ratio, runs, grid)
    if "reason" in arm:
        return {**rest, "reason": f"{rest['reason']}; {arm['reason']}"}
    return {**arm, "found_by": "armature"}


def rest_evidence(voltage_v: np.ndarray, current_a: np.ndarray, theta_rad: np.ndarray, dt_s: float,
                  gear_ratio: float, runs: list[tuple[int, int]]) -> dict[str, float | str]:
    """``found`` "yes" / "no" with the offset (A), its t, the samples and stretches read, and a
    sentence of evidence; the samples are taken inside each run (the filters never cross one)."""
    n_hold = max(int(round(HOLD_S / dt_s)), 2)
    per = max(int(round(CLUSTER_S / dt_s)), 1)
    vals, cid, c0 = [], [], 0
    for a, b in runs:
        if b - a < max(WINDOW, n_hold) + 1:
            continue
        w, noise = motor_speed(theta_rad[a:b], gear_ratio, dt_s)
        still = np.abs(w) <= 3.0 * noise + 1e-12
        zero = np.abs(voltage_v[a:b]) < 1e-9
        ok = _held(zero, n_hold) & _held(still, n_hold)
        ok[:WINDOW // 2] = ok[len(ok) - WINDOW // 2:] = False  # the filter's extrapolated edges
        k = np.nonzero(ok)[0]
        vals.append(current_a[a:b][k])
        cid.append(c0 + k // per)
        c0 += (b - a) // per + 1
    x = np.concatenate(vals) if vals else np.zeros(0)
    g = np.concatenate(cid) if cid else np.zeros(0, int)
    clusters = np.unique(g)
    if len(clusters) < MIN_CLUSTERS:
        return {"found": "no", "reason": f"fewer than {MIN_CLUSTERS} stretches of {CLUSTER_S:g} s at rest with zero "
                                         "command: the current's zero cannot be read", "n_samples": float(x.size)}
    beta, se = robust_ols(np.ones((x.size, 1)), x, np.searchsorted(clusters, g))
    m = float(beta[0])
    t = m / max(float(se[0]), 1e-12)
    found = abs(t) >= MIN_T
    return {"found": "yes" if found else "no", "offset_a": m, "t": t, "n_samples": float(x.size),
            "clusters": float(len(clusters)),
            "evidence": (f"at rest with zero command ({x.size} samples in {len(clusters)} stretches of "
                         f"{CLUSTER_S:g} s) "
                         f"the current reads {1e3 * m:.2f} mA on average (t = {t:.1f}; found when |t| >= {MIN_T:g}): "
                         "the true current is zero there")}


def armature_evidence(voltage_v: np.ndarray, current_a: np.ndarray, theta_rad: np.ndarray, dt_s: float,
                      gear_ratio: float, runs: list[tuple[int, int]],
                      grid: dict | None = None) -> dict[str, float | str]:
    """The offset as the intercept of i = (v_t - K_e w)/R + offset on the samples whose command was
    held for ``HOLD_S`` (module docstring); ``reason`` when the log cannot tell it. ``grid`` as for
    ``offset_evidence``."""
    grid = quantization_evidence(theta_rad, runs, gear_ratio) if grid is None else grid
    step = float(grid["step_rad"]) * gear_ratio if grid.get("found") == "yes" else 0.0
    if step > ARMATURE_MAX_STEP_RAD:
        return {"found": "no", "reason": f"the readings' step at the motor is {step:.3g} rad (above "
                                         f"{ARMATURE_MAX_STEP_RAD:g}): its speed is too rough for the armature "
                                         "equation"}
    n_hold = max(int(round(HOLD_S / dt_s)), 2)
    per = max(int(round(CLUSTER_S / dt_s)), 1)
    v_max = float(np.max(np.abs(voltage_v)))
    v_cap = ARMATURE_V_SHARE * v_max
    vs, ws, cs, cid, c0 = [], [], [], [], 0
    for a, b in runs:
        if b - a < max(WINDOW, n_hold) + 1:
            continue
        v = voltage_v[a:b]
        w, _ = motor_speed(theta_rad[a:b], gear_ratio, dt_s)
        ok = _held(np.abs(np.diff(v, prepend=v[0])) < 1e-9, n_hold) & (np.abs(v) <= v_cap)
        ok[:WINDOW // 2] = ok[len(ok) - WINDOW // 2:] = False
        k = np.nonzero(ok)[0]
        vs.append(v[k])
        ws.append(w[k])
        cs.append(current_a[a:b][k])
        cid.append(c0 + k // per)
        c0 += (b - a) // per + 1
    v, w, i = (np.concatenate(z) if z else np.zeros(0) for z in (vs, ws, cs))
    g = np.unique(np.concatenate(cid), return_inverse=True)[1] if cid else np.zeros(0, int)
    _, counts = np.unique(np.round(v, 6), return_counts=True)
    side = min(int(np.sum(v > 1e-9)), int(np.sum(v < -1e-9)))
    ones = np.ones(v.size)
    if side < ARMATURE_MIN_SIDE or int(np.sum(counts >= 10)) < ARMATURE_MIN_LEVELS \
            or (g.max() + 1 if g.size else 0) < ARMATURE_MIN_CLUSTERS \
            or _conditioning(np.column_stack([ones, v, w])) < ARMATURE_MIN_COND:
        return {"found": "no", "reason": "the held commands (both signs, three levels, eight stretches of "
                                         f"{CLUSTER_S:g} s) do not separate an offset from 1/R and K_e/R"}
    lin, lin_se = robust_ols(np.column_stack([ones, v, w]), i, g)

    def design(share):
        return np.column_stack([ones, np.sign(v) * np.maximum(np.abs(v) - share * v_max, 0.0), w])

    def ssr(share):
        x = design(share)
        return float(np.sum((i - x @ np.linalg.lstsq(x, i, rcond=None)[0]) ** 2))

    # the dead zone profiled: a grid, then a bounded search between the best point's neighbours (a
    # band off by 8 % left 7 mA in the intercept beside one: bench 840/13, a dead zone + a delay)
    prof = [ssr(sh) for sh in DEADZONE_SHARES]
    k = int(np.argmin(prof))
    lo, hi = DEADZONE_SHARES[max(k - 1, 0)], DEADZONE_SHARES[min(k + 1, len(DEADZONE_SHARES) - 1)]
    share = float(minimize_scalar(ssr, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4}).x) \
        if hi > lo else float(lo)
    share = share if ssr(share) <= prof[k] else float(DEADZONE_SHARES[k])
    x = design(share)
    if _conditioning(x) < ARMATURE_MIN_COND:
        return {"found": "no", "reason": "with a dead zone the held commands do not separate an offset"}
    dz, dz_se = robust_ols(x, i, g)
    t_lin, t_dz = lin[0] / lin_se[0], dz[0] / dz_se[0]
    t = float(np.sign(t_dz) * min(abs(t_lin), abs(t_dz))) if t_lin * t_dz > 0 else 0.0
    m = float(dz[0])
    return {"found": "yes" if abs(t) >= MIN_T else "no", "offset_a": m, "t": t, "t_linear": float(t_lin),
            "t_deadzone": float(t_dz), "deadzone_v": float(share * v_max),
            "n_samples": float(v.size), "clusters": float(g.max() + 1),
            "evidence": (f"on {v.size} samples whose command was held {HOLD_S * 1e3:g} ms ({g.max() + 1} stretches of "
                         f"{CLUSTER_S:g} s) the armature equation i = (v - K_e w)/R + offset reads {1e3 * m:.2f} mA "
                         f"(t = {t_dz:.1f} with a dead zone of {share * v_max:.3g} V, {t_lin:.1f} "
                         f"without; found when both give |t| >= {MIN_T:g})")}
