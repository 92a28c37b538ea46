"""A detent behind a coarse angle reading, read off the current's response (issue 12, sixteenth session; a what-if).

usage: CODE=dir python coarsecog.py CAPTURE.pkl
Per captured case (capture.py): the head reading interpolated between its changes (a change between samples k and
k+1 puts the true angle on the boundary between the two readings at k + 1/2), the motor speed from that angle,
the torque balance y = J dw/dt + b w - K_T i; a detent T = sum_h a_h sin(h p theta) + b_h cos(h p theta) that the
rotor's inertia filters out of the (interpolated) acceleration shows in y low-passed by the mechanical time
constant tau = J / (b + K_T K_e / R): columns g_h sin(h p theta - phi_h), g_h = 1 / sqrt(1 + (h p w tau)^2),
phi_h = atan(h p w tau). Steady samples only (the neighbouring intervals between changes within 25 %).
Fitted on the fit blocks per p, the best p tested on the choice blocks (beta, cluster-robust t) as detent.py."""
import os, pickle, sys

import numpy as np

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import detent as D
from backend.analysis.diagnosis.cogging import huber_weights
from backend.analysis.diagnosis.quant import reading_step

STEADY = 0.25


def interp_rows(data, drive, ranges, runs):
    n = drive.gear_ratio
    R, kt, ke = drive.resistance_ohm, drive.torque_constant_nm_per_a, drive.back_emf_constant_v_s_per_rad
    cols, cid, c0 = [], [], 0
    per = max(int(round(D.CLUSTER_S / data.dt_s)), 1)
    for a, b in ranges:
        for ra, rb in runs:
            x0, x1 = max(a, ra), min(b, rb)
            if x1 - x0 < 50:
                continue
            r = data.theta_rad[x0:x1]
            k = np.flatnonzero(np.diff(r) != 0)
            if k.size < 4:
                continue
            tk, bk = k + 0.5, 0.5 * (r[k] + r[k + 1])
            idx = np.arange(x1 - x0, dtype=float)
            th = np.interp(idx, tk, bk) * n
            seg = np.searchsorted(tk, idx) - 1  # interval between knots seg, seg + 1
            dur = np.diff(tk)
            slope = np.diff(bk) / dur
            ok = (seg >= 1) & (seg < len(dur) - 1)
            s = np.clip(seg, 1, len(dur) - 2)
            d0, d1, d2 = dur[s - 1], dur[s], dur[s + 1]
            same = (np.sign(slope[s - 1]) == np.sign(slope[s])) & (np.sign(slope[s]) == np.sign(slope[s + 1]))
            steady = ok & same & (np.abs(d0 / d1 - 1) < STEADY) & (np.abs(d2 / d1 - 1) < STEADY)
            w = np.where(ok, slope[s] * n / data.dt_s, 0.0)
            acc = np.where(ok, (slope[s + 1] - slope[s - 1]) / (0.5 * (d0 + d2) + d1) * n / data.dt_s ** 2, 0.0)
            i = data.current_a[x0:x1]
            y = drive.inertia_kg_m2 * acc + drive.viscous_damping_nm_s_per_rad * w - kt * i
            m = steady
            cols.append(np.column_stack([th, w, acc, i, y])[m])
            cid.append(c0 + np.arange(x1 - x0)[m] // per)
            c0 = int(c0 + (x1 - x0) // per + 1)
    if not cols:
        return None
    th, w, acc, i, y = np.concatenate(cols).T
    tau = drive.inertia_kg_m2 / (drive.viscous_damping_nm_s_per_rad + kt * ke / R)
    return th, w, acc, i, y, np.concatenate(cid), tau


def design(th, w, p, tau, harmonics=D.HARMONICS):
    out = []
    for h in range(1, harmonics + 1):
        om = h * p * w * tau
        g, ph = 1.0 / np.sqrt(1.0 + om ** 2), np.arctan(om)
        out += [g * np.sin(h * p * th - ph), g * np.cos(h * p * th - ph)]
    return np.column_stack(out)


def nuis(w, acc):
    return np.column_stack([acc, w, np.sign(w), np.ones_like(w)])


def fit(rows, p):
    th, w, acc, _i, y, _c, tau = rows
    f = design(th, w, p, tau)
    full = np.column_stack([nuis(w, acc), f])
    wt = huber_weights(full, y, np.ones_like(y))
    sw = np.sqrt(wt)
    a0 = nuis(w, acc) * sw[:, None]
    yy = y * sw
    r0 = yy - a0 @ np.linalg.lstsq(a0, yy, rcond=None)[0]
    c = np.linalg.lstsq(full * sw[:, None], yy, rcond=None)[0]
    r1 = yy - (full * sw[:, None]) @ c
    return 1 - float(r1 @ r1) / float(r0 @ r0), c[4:]


def held(rows, p, coef):
    th, w, acc, _i, y, cid, tau = rows
    x = np.column_stack([nuis(w, acc), design(th, w, p, tau) @ coef])
    wt = huber_weights(x, y, np.ones_like(y))
    sw = np.sqrt(wt)
    beta, se, share = D._last_beta(x * sw[:, None], y * sw, cid, wt > 0)
    return beta, beta / se, share


if __name__ == "__main__":
    for rec in pickle.load(open(sys.argv[1], "rb")):
        data, drive, bl = rec["data"], rec["drive"], rec["blocks"]
        fr = interp_rows(data, drive, bl["fit"], data.run_ranges)
        sr = interp_rows(data, drive, bl["choice"], data.run_ranges)
        cog = rec["eff"].get("cogging_torque") or {}
        tp = cog.get("periods_per_rev", cog.get("per_rev"))
        step = reading_step(data.theta_rad) * drive.gear_ratio
        if fr is None or sr is None:
            print(rec["gen"], rec["seed"], rec["i"], "no rows"); continue
        res = []
        for p in range(1, D.MAX_PERIODS + 1):
            s, c = fit(fr, p)
            b, t, sh = held(sr, p, c)
            s2, c2 = fit(sr, p)
            b2, t2, _ = held(fr, p, c2)
            res.append((s, p, b, t, b2, t2))
        best = max(res)
        tx = max(res, key=lambda r: (r[3] + r[5]))
        line = " ".join(f"{p}:{t:.1f}/{t2:.1f}" for s, p, b, t, b2, t2 in res)
        print(f"{rec['gen']} {rec['seed']}/{rec['i']} true p {tp} step {step:.2f} rows {len(fr[0])}/{len(sr[0])} "
              f"tau {fr[6]*1e3:.1f} ms | best share p={best[1]} share {best[0]:.3f} beta {best[2]:.2f} t {best[3]:.1f} "
              f"rev {best[5]:.1f} | max crossed p={tx[1]} {(tx[3]+tx[5])/np.sqrt(2):.1f}", flush=True)
        print("    ", line, flush=True)
