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
"""

from __future__ import annotations

import numpy as np

from .cogging import WINDOW, motor_speed

HOLD_S = 0.02
CLUSTER_S = 0.05
MIN_T = 8.0
MIN_CLUSTERS = 5


def _held(mask: np.ndarray, n_hold: int) -> np.ndarray:
    """True where ``mask`` held over the last ``n_hold`` samples (the sample itself included)."""
    c = np.concatenate([[0], np.cumsum(mask.astype(int))])
    k = np.arange(len(mask))
    lo = np.maximum(k + 1 - n_hold, 0)
    return (c[k + 1] - c[lo] == n_hold) & (k + 1 >= n_hold)


def offset_evidence(voltage_v: np.ndarray, current_a: np.ndarray, theta_rad: np.ndarray, dt_s: float,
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
    m = float(np.mean(x))
    s = np.array([np.sum(x[g == c] - m) for c in clusters])
    se = max(float(np.sqrt(np.sum(s**2))) / x.size, 1e-12)
    t = m / se
    found = abs(t) >= MIN_T
    return {"found": "yes" if found else "no", "offset_a": m, "t": t, "n_samples": float(x.size),
            "clusters": float(len(clusters)),
            "evidence": (f"at rest with zero command ({x.size} samples in {len(clusters)} stretches of "
                         f"{CLUSTER_S:g} s) "
                         f"the current reads {1e3 * m:.2f} mA on average (t = {t:.1f}; found when |t| >= {MIN_T:g}): "
                         "the true current is zero there")}
