"""``bench api``'s figures: latency percentiles with intervals (a moving-block bootstrap over
time), the stream's losses at every WebSocket client, the loop watch's per-phase summary.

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


def p50_p99_ms(lat: np.ndarray) -> dict:
    return {"p50_ms": float(np.nanpercentile(lat, 50) * 1e3), "p99_ms": float(np.nanpercentile(lat, 99) * 1e3)}


def stream_losses(out: dict, period_s: float = 0.002) -> tuple[int, int, int]:
    """(samples missing in the device's sample clock, gaps, steps of the host time base)."""
    dev = np.asarray(out.get("device_times", []))
    host = np.asarray(out.get("host_times", []))
    if dev.size < 2:
        return 0, 0, 0
    d = np.diff(dev)
    missing = np.rint(d / period_s).astype(int) - 1
    gaps = int(np.sum(np.abs(d - period_s) > 1e-6))
    steps = int(np.sum(np.abs(np.diff(host) - period_s) > 1e-6))
    return int(np.sum(np.abs(missing))), gaps, steps


def ws_summary(readers: list[dict], period_s: float = 0.002) -> dict:
    """One round's clients. ``ws_samples_lost``: over the device-time window every client covered,
    the samples of the transmitter's 2 ms clock a client did not get, summed over the clients; a
    client that subscribed late or stopped reading early misses samples no one lost."""
    counts = [len(r.get("device_times", [])) for r in readers]
    losses = [stream_losses(r, period_s) for r in readers]
    times = [np.asarray(r.get("device_times", [])) for r in readers]
    common = []
    if times and all(t.size for t in times):
        lo, hi = max(t[0] for t in times), min(t[-1] for t in times)
        common = [int(np.sum((t >= lo - 1e-9) & (t <= hi + 1e-9))) for t in times]
    expected = int(round((hi - lo) / period_s)) + 1 if common else 0
    lost = sum(expected - c for c in common) if common else sum(m for m, _, _ in losses)
    return {"ws_samples_per_client": counts, "ws_samples_in_common_window_per_client": common,
            "ws_gaps_per_client": [g for _, g, _ in losses],
            "ws_missing_samples_per_client": [m for m, _, _ in losses],
            "ws_host_time_steps_per_client": [s for _, _, s in losses],
            "ws_dropped_per_client": [r.get("dropped", 0) for r in readers],
            "ws_samples_lost": int(lost) if counts else None}


def loop_summary(loops: list[dict]) -> dict:
    """Per phase, over the rounds: callbacks over 2/5/10 ms of loop-thread CPU per second, the
    longest, the loop's CPU share, and the callbacks that used the most of it (last round)."""
    out = {}
    for phase in ("idle", "loaded"):
        got = [lp[phase] for lp in loops if phase in lp]
        if not got:
            continue
        wall = sum(g["wall_s"] for g in got)
        out[phase] = {"loop_cpu_s_per_s": float(np.mean([g["loop_cpu_s_per_s"] for g in got])),
                      **{f"callbacks_over_{t}_ms_per_s": sum(g[f"callbacks_over_{t}_ms"] for g in got) / wall
                         for t in (2, 5, 10)},
                      "max_callback_ms": max(g["max_callback_ms"] for g in got),
                      "cpu_ms_by_callback_last_round": got[-1]["cpu_ms_by_callback"]}
    return out
