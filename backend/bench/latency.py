"""Latency percentiles with intervals for ``bench api``: a moving-block bootstrap over time.

Request latencies under load come in bursts (one long callback on the service's loop delays every
request due meanwhile), so resampling single requests would understate the uncertainty. The
bootstrap resamples whole blocks of ``block`` consecutive requests (1 s at 100 requests/s) from
every repetition pooled, and reports the 2.5/97.5 % quantiles of the percentile over ``n_boot``
resamples (seeded: the same latencies give the same interval).
"""

from __future__ import annotations

import numpy as np

PERCENTILES = (50, 95, 99)


def _blocks(runs: list[np.ndarray], block: int) -> list[np.ndarray]:
    out = []
    for lat in runs:
        lat = lat[np.isfinite(lat)]
        out += [lat[i:i + block] for i in range(0, len(lat) - block + 1, block)] or ([lat] if lat.size else [])
    return out


def _resample(blocks: list[np.ndarray], rng: np.random.Generator) -> np.ndarray:
    pick = rng.integers(0, len(blocks), len(blocks))
    return np.concatenate([blocks[i] for i in pick])


def percentiles_ms(runs: list[np.ndarray], block: int = 100, n_boot: int = 2000, seed: int = 0) -> dict:
    """``{"p50_ms": {"value": v, "ci95": [lo, hi]}, "p95_ms": ..., "p99_ms": ...}`` of the pooled runs (s in)."""
    pooled = np.concatenate([r[np.isfinite(r)] for r in runs]) * 1e3
    blocks = [b * 1e3 for b in _blocks(runs, block)]
    rng = np.random.default_rng(seed)
    boot = np.array([np.percentile(_resample(blocks, rng), PERCENTILES) for _ in range(n_boot)])
    return {f"p{q}_ms": {"value": float(np.percentile(pooled, q)),
                         "ci95": [float(np.percentile(boot[:, i], 2.5)), float(np.percentile(boot[:, i], 97.5))]}
            for i, q in enumerate(PERCENTILES)}


def ratio(num: list[np.ndarray], den: list[np.ndarray], q: float = 99, block: int = 100, n_boot: int = 2000,
          seed: int = 1) -> dict:
    """The ratio of the ``q``-th percentiles of two sets of runs, with its bootstrap interval (each set
    resampled on its own: they were measured apart)."""
    bn, bd = _blocks(num, block), _blocks(den, block)
    rng = np.random.default_rng(seed)
    boot = np.array([np.percentile(_resample(bn, rng), q) / np.percentile(_resample(bd, rng), q)
                     for _ in range(n_boot)])
    value = np.percentile(np.concatenate(num), q) / np.percentile(np.concatenate(den), q)
    return {"value": float(value), "ci95": [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))]}
