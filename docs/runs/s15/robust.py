"""What-if on captured detent-test inputs (docs/runs/s15/cogp.py pickles): the detent test with Huber
weights (a robust M-estimate, iteratively reweighted) in its fits and held-out scales, against the
current test. usage: CODE=dir [HUBER_K=1.345] python robust.py PKL ... -> one JSON line per case and a summary
on stderr (cogging found among the cases with cogging; false alarms among those without)."""
import json, os, pickle, sys

import numpy as np

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import detent as D
from backend.analysis.diagnosis import cogging as C

K = float(os.environ.get("HUBER_K", 1.345))
ITER = 3
orig_series, orig_held = D.series_fit, D._held_out


def huber(r: np.ndarray, used: np.ndarray) -> np.ndarray:
    s = 1.4826 * float(np.median(np.abs(r[used]))) if used.any() else 0.0
    if s <= 0:
        return np.ones_like(r)
    a = np.abs(r) / (K * s)
    return np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))


def series_fit_robust(th, w, acc, y, p, dt_s, harmonics, moving, cutoff_share=C.CUTOFF_SHARE, robust=True):
    wt = C.slow_weights(w, p, dt_s, moving, cutoff_share)
    if wt.sum() < C.MIN_WEIGHT:
        return None
    nuis = C.nuisance(w, acc)
    a1f = np.column_stack([nuis, C.fourier(th, p, harmonics)])
    h = np.ones_like(y)
    for _ in range(ITER + 1):
        sw = np.sqrt(wt * h)
        a1, yy = a1f * sw[:, None], y * sw
        c = np.linalg.lstsq(a1, yy, rcond=None)[0]
        r = y - a1f @ c
        h_new = huber(r, wt > 0)
        if _ == ITER:
            break
        h = h_new
    sw = np.sqrt(wt * h)
    a0, yy = nuis * sw[:, None], y * sw
    r0 = yy - a0 @ np.linalg.lstsq(a0, yy, rcond=None)[0]
    r1 = yy - (a1f * sw[:, None]) @ c
    ss0 = float(r0 @ r0)
    if ss0 <= 0:
        return None
    return 1.0 - float(r1 @ r1) / ss0, c[4:]


def held_out_robust(rows, p, coef, dt_s):
    th, w, acc, _i, y, cid = rows
    wt = C.slow_weights(w, p, dt_s, C.moving_samples(w), D.WEIGHT_CUTOFF_SHARE)
    if wt.sum() < C.MIN_WEIGHT:
        return None
    xf = np.column_stack([C.nuisance(w, acc), C.fourier(th, p, D.HARMONICS) @ coef])
    h = np.ones_like(y)
    for _ in range(ITER):
        sw = np.sqrt(wt * h)
        c = np.linalg.lstsq(xf * sw[:, None], y * sw, rcond=None)[0]
        h = huber(y - xf @ c, wt > 0)
    sw = np.sqrt(wt * h)
    beta, se, share = D._last_beta(xf * sw[:, None], y * sw, cid, wt > 0)
    return {"beta": beta, "t": beta / se, "share_choice": share, "clusters": float(len(np.unique(cid[wt > 0])))}


def run(c, robust: bool):
    D.series_fit, D._held_out = (series_fit_robust, held_out_robust) if robust else (orig_series, orig_held)
    data = c["data"]
    ev = D.detent_evidence(data, c["fit"], data, c["choice"], c["drive"])
    return ev


tot = {"cog": 0, "found0": 0, "found1": 0, "non": 0, "fa0": 0, "fa1": 0, "p0": 0, "p1": 0}
for path in sys.argv[1:]:
    for c in pickle.load(open(path, "rb")):
        e0, e1 = run(c, False), run(c, True)
        cog = "cogging_torque" in c["names"]
        tp = c.get("true_p")
        if tp is None:  # docs/runs/s13/capture.py's records carry the truth in eff
            t = c["eff"].get("cogging_torque") or {}
            tp = t.get("periods_per_rev", t.get("per_rev"))
        rec = {"gen": c["gen"], "seed": c["seed"], "i": c["i"], "names": c["names"], "true_p": tp,
               "found0": e0.get("found"), "p0": e0.get("periods_per_rev"), "t0": e0.get("t"), "tc0": e0.get("t_crossed"),
               "found1": e1.get("found"), "p1": e1.get("periods_per_rev"), "t1": e1.get("t"), "tc1": e1.get("t_crossed")}
        print(json.dumps(rec), flush=True)
        if cog:
            tot["cog"] += 1
            tot["found0"] += e0.get("found") == "yes"
            tot["found1"] += e1.get("found") == "yes"
            tot["p0"] += e0.get("found") == "yes" and e0.get("periods_per_rev") == tp
            tot["p1"] += e1.get("found") == "yes" and e1.get("periods_per_rev") == tp
        else:
            tot["non"] += 1
            tot["fa0"] += e0.get("found") == "yes"
            tot["fa1"] += e1.get("found") == "yes"
print(json.dumps(tot), file=sys.stderr)
