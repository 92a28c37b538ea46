"""Encoder quantization read off the reading grid: the readings of a quantizing encoder sit on
multiples of one step q, so every change between consecutive readings is an integer multiple of
q. The evidence is the share of changes that are (within 1 % of q), and the step gives the count
per turn at the head (2 pi / q) or at the motor (2 pi / (q N)), whichever is closer to an integer.
"""

from __future__ import annotations

import numpy as np

ON_GRID = 0.95
MIN_CHANGES = 20


def quantization_evidence(pos: np.ndarray, runs, gear_ratio: float | None = None,
                          unit: str = "rad") -> dict[str, float | str]:
    d = np.concatenate([np.abs(np.diff(pos[a:b])) for a, b in runs])
    scale = max(float(np.max(np.abs(pos))), 1e-12)
    d = d[d > 1e-9 * scale]
    if d.size < MIN_CHANGES:
        return {"found": "no", "reason": "too few changes of the reading"}
    q = float(np.min(d))
    ratio = d / q
    on = float(np.mean(np.abs(ratio - np.round(ratio)) < 0.01))
    if on < ON_GRID:
        q = float(np.percentile(d, 1))
        ratio = d / q
        on = float(np.mean(np.abs(ratio - np.round(ratio)) < 0.01))
    out: dict[str, float | str] = {f"step_{unit}": q, "on_grid_fraction": on, "n_changes": float(d.size),
                                   "single_step_fraction": float(np.mean(np.round(ratio) == 1))}
    found = on >= ON_GRID
    if unit == "rad":
        cands = [(2 * np.pi / q, "head")] + ([(2 * np.pi / (q * gear_ratio), "motor")] if gear_ratio else [])
        c, loc = min(cands, key=lambda cl: abs(cl[0] - round(cl[0])) / cl[0])
        out.update(counts_per_rev=float(round(c)), location=loc)
        found = found and c <= 2**20
    out["found"] = "yes" if found else "no"
    turn = f" ({int(out['counts_per_rev'])} counts per {out['location']} turn)" if unit == "rad" else ""
    out["evidence"] = f"{100 * on:.1f} % of {d.size} reading changes are integer multiples of {q:.6g} {unit}{turn}"
    return out
