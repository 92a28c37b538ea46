"""A detent torque with its own phase on each side of a play, on captured inputs: usage sides.py PKL ...

Beside a gear play the head angle places the motor n b / 2 ahead or behind, by the side of the play the
motor pushes on, which in slow motion against friction is the side of the motion: harmonics 1-3 of
p theta_m times [w > 0] and times [w < 0] (12 columns). Fitted on the fit blocks at each p, tested on the
choice blocks, and crossed (as detent._scan). Prints per case the best passing figures as JSON lines."""
import json
import os
import pickle
import sys

import numpy as np

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import detent as D
from backend.analysis.diagnosis.cogging import MAX_PERIODS, fourier, moving_samples, nuisance, slow_weights, torque_rows
from backend.analysis.diagnosis.quant import reading_step


def cols(th, w, p):
    f = fourier(th, p, D.HARMONICS)
    return np.column_stack([f * (w > 0)[:, None], f * (w < 0)[:, None]])


def fit(rows, p, dt):
    th, w, acc, _i, y, _c = rows
    wt = slow_weights(w, p, dt, moving_samples(w), D.WEIGHT_CUTOFF_SHARE)
    if wt.sum() < 2.0:
        return None
    sw = np.sqrt(wt)
    nu = nuisance(w, acc) * sw[:, None]
    a1 = np.column_stack([nuisance(w, acc), cols(th, w, p)]) * sw[:, None]
    yy = y * sw
    r0 = yy - nu @ np.linalg.lstsq(nu, yy, rcond=None)[0]
    c = np.linalg.lstsq(a1, yy, rcond=None)[0]
    r1 = yy - a1 @ c
    return 1 - float(r1 @ r1) / max(float(r0 @ r0), 1e-300), c[4:]


def held(rows, p, coef, dt):
    th, w, acc, _i, y, cid = rows
    wt = slow_weights(w, p, dt, moving_samples(w), D.WEIGHT_CUTOFF_SHARE)
    if wt.sum() < 2.0:
        return None
    sw = np.sqrt(wt)
    x = np.column_stack([nuisance(w, acc), cols(th, w, p) @ coef]) * sw[:, None]
    beta, se, share = D._last_beta(x, y * sw, cid, wt > 0)
    return beta, beta / se


for path in sys.argv[1:]:
    for c in pickle.load(open(path, "rb")):
        data, drive = c["data"], c["drive"]
        fr = torque_rows(data, drive, c["fit"], data.run_ranges, D.CLUSTER_S)
        sr = torque_rows(data, drive, c["choice"], data.run_ranges, D.CLUSTER_S)
        step = reading_step(data.theta_rad) * drive.gear_ratio
        res = []
        for p in range(1, MAX_PERIODS + 1):
            if fr is None or sr is None or p * step > 0.5 * np.pi:
                break
            f1, f2 = fit(fr, p, data.dt_s), fit(sr, p, data.dt_s)
            if f1 is None or f2 is None:
                continue
            h1, h2 = held(sr, p, f1[1], data.dt_s), held(fr, p, f2[1], data.dt_s)
            if h1 is None or h2 is None:
                continue
            res.append({"p": p, "share_fit": f1[0], "share_choice": f2[0], "beta": h1[0], "t": h1[1],
                        "beta_rev": h2[0], "t_rev": h2[1], "t_crossed": (h1[1] + h2[1]) / np.sqrt(2)})
        tp = c["eff"].get("cogging_torque") or {}
        print(json.dumps({"gen": c["gen"], "seed": c["seed"], "i": c["i"], "names": list(c["names"]),
                          "true_p": tp.get("periods_per_rev", tp.get("per_rev")), "res": res}), flush=True)
