"""A block-wise cross-validated detent test on captured inputs (capture.py): usage kfold.py PKL ...

Per case: the torque-balance rows of every fit and choice block (never a test block); per period
count p, harmonics 1-3 of p theta_m fitted on all blocks but one predict the left-out block's
residual; the out-of-fold detent torque of all blocks is then regressed beside the nuisance
columns (cluster-robust t, as detent._held_out). Prints one JSON line per case with the figures
at every p and the current detent_evidence answer."""
import json
import os
import pickle
import sys

import numpy as np

sys.path.insert(0, os.environ.get("CODE", "/work/main"))
from backend.analysis.diagnosis import detent as D
from backend.analysis.diagnosis.cogging import (MAX_PERIODS, fourier, moving_samples, nuisance, series_fit,
                                                slow_weights, torque_rows)
from backend.analysis.diagnosis.quant import reading_step


def block_rows(data, drive, ranges):
    out = []
    for r in ranges:
        rows = torque_rows(data, drive, [r], data.run_ranges, D.CLUSTER_S)
        if rows is not None:
            out.append(rows)
    return out


def cat(rows_list):
    cols = [np.concatenate([r[j] for r in rows_list]) for j in range(5)]
    cid, off = [], 0
    for r in rows_list:
        cid.append(r[5] + off)
        off = int(cid[-1].max()) + 1
    return (*cols, np.concatenate(cid))


def kfold_p(blocks, p, dt):
    preds = []
    for k in range(len(blocks)):
        train = cat([b for j, b in enumerate(blocks) if j != k])
        th, w, acc, _i, y, _c = train
        fit = series_fit(th, w, acc, y, p, dt, D.HARMONICS, moving_samples(w))
        if fit is None:
            preds.append(np.zeros(len(blocks[k][0])))
            continue
        preds.append(fourier(blocks[k][0], p, D.HARMONICS) @ fit[1])
    allr = cat(blocks)
    th, w, acc, _i, y, cid = allr
    wt = slow_weights(w, p, dt, moving_samples(w))
    if wt.sum() < 2.0:
        return None
    sw = np.sqrt(wt)
    x = np.column_stack([nuisance(w, acc), np.concatenate(preds)]) * sw[:, None]
    beta, se, share = D._last_beta(x, y * sw, cid, wt > 0)
    return {"p": p, "beta": beta, "t": beta / se, "share": share}


def main():
    for path in sys.argv[1:]:
        for c in pickle.load(open(path, "rb")):
            data, drive = c["data"], c["drive"]
            ranges = sorted(c["fit"] + c["choice"])
            blocks = block_rows(data, drive, ranges)
            step = reading_step(data.theta_rad) * drive.gear_ratio
            res = []
            if len(blocks) >= 3:
                for p in range(1, MAX_PERIODS + 1):
                    if p * step > 0.5 * np.pi:
                        break
                    r = kfold_p(blocks, p, data.dt_s)
                    if r is not None:
                        res.append(r)
            cur = D.detent_evidence(data, c["fit"], data, c["choice"], drive)
            tp = (c["eff"].get("cogging_torque") or {})
            true_p = tp.get("periods_per_rev", tp.get("per_rev"))
            print(json.dumps({"gen": c["gen"], "seed": c["seed"], "i": c["i"], "names": list(c["names"]),
                              "true_p": true_p, "cur": cur.get("found"), "cur_p": cur.get("periods_per_rev"),
                              "kf": res}), flush=True)


main()
