"""Encoder quantization read off the reading grid: the readings of a quantizing encoder sit on
multiples of one step q, so every change between consecutive readings is an integer multiple of
q. The evidence is the share of changes that are (within 1 % of q), and the step gives the count
per turn at the head (2 pi / q) or at the motor (2 pi / (q N)), whichever is closer to an integer.
"""

from __future__ import annotations

import numpy as np

ON_GRID = 0.95
# fewest changes read (eighth session, was 20): a continuous reading's change lies within 1 % of q of
# a multiple of q by chance with probability 0.02, so 7 changes beside the smallest all on the grid
# happen by chance about once in 1e12; a 24-count head encoder moved slowly changes 16 times in 6 s
# (benchmark 812/4), and below 20 its grid was neither reported nor used to bound the detent test
MIN_CHANGES = 8


def reading_changes(pos: np.ndarray, runs=None) -> np.ndarray:
    """|changes| between consecutive readings inside each run (``runs``: (start, end) pairs, the
    whole log by default), those clearly above floating-point rounding."""
    runs = runs or [(0, len(pos))]
    d = np.concatenate([np.abs(np.diff(pos[a:b])) for a, b in runs])
    return d[d > 1e-9 * max(float(np.max(np.abs(pos))), 1e-12)]


def on_grid_share(d: np.ndarray, q: float) -> float:
    """Share of the changes ``d`` that are integer multiples of ``q`` (within 1 % of q)."""
    ratio = d / q
    return float(np.mean(np.abs(ratio - np.round(ratio)) < 0.01))


def reading_step(theta: np.ndarray) -> float:
    """The reading's step when it sits on a grid (a quantizing encoder: the grid test of
    ``quantization_evidence`` at the smallest change, over the whole log), else 0."""
    d = reading_changes(theta)
    if d.size < MIN_CHANGES:
        return 0.0
    q = float(np.min(d))
    return q if on_grid_share(d, q) >= ON_GRID else 0.0


def quantization_evidence(pos: np.ndarray, runs, gear_ratio: float | None = None,
                          unit: str = "rad") -> dict[str, float | str]:
    d = reading_changes(pos, runs)
    if d.size < MIN_CHANGES:
        return {"found": "no", "reason": "too few changes of the reading", "n_changes": float(d.size)}
    q = float(np.min(d))
    on = on_grid_share(d, q)
    if on < ON_GRID:
        q = float(np.percentile(d, 1))
        on = on_grid_share(d, q)
    ratio = d / q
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


SPARSE_CHANGES = 200


def sparse_reading_note(quant: dict) -> str:
    """What a log whose position reading rarely changes cannot identify ("" when it changes often
    enough). A coarse encoder is found from its grid (``quantization_evidence``), but with a few
    dozen reading changes a second effect cannot be told from the grid's own error (sixth session:
    benchmark pairs beside a 24-count head encoder, 28-39 changes in 6 s, and a 64-count one,
    67-117 changes, were missed; with 256 counts and more, 281 or more changes, they were found).
    ``quant``: the reading's ``quantization_evidence`` (its change count; none without position readings)."""
    if "n_changes" not in quant or quant["n_changes"] >= SPARSE_CHANGES:
        return ""
    n = int(quant["n_changes"])
    grid = (f" on a grid of {int(quant['counts_per_rev'])} counts per {quant['location']} turn"
            if quant.get("found") == "yes" and "counts_per_rev" in quant else "")
    return (f"effects beside the position reading: it changes only {n} times in this log{grid}, too few to tell "
            f"a further effect from the reading's own steps (below {SPARSE_CHANGES}); log longer or with faster "
            "motion, or use a finer encoder")
