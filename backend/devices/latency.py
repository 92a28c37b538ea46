"""Latency samples per key, summarised (the drivers record link latency and round trips here)."""

from __future__ import annotations

import math
from collections import deque


class LatencyStats:
    """Latency samples per key (the newest ``keep``), summarised as count/mean/min/p50/p95/max in s."""

    def __init__(self, keep: int = 10_000):
        self.keep = keep
        self._samples: dict[str, deque[float]] = {}

    def record(self, key: str, latency_s: float) -> None:
        self._samples.setdefault(key, deque(maxlen=self.keep)).append(float(latency_s))

    def keys(self) -> list[str]:
        return sorted(self._samples)

    def summary(self, key: str) -> dict[str, float]:
        xs = sorted(self._samples.get(key, ()))
        if not xs:
            return {"count": 0}

        def q(f: float) -> float:
            return xs[min(len(xs) - 1, int(math.floor(f * (len(xs) - 1) + 0.5)))]

        return {"count": len(xs), "mean_s": sum(xs) / len(xs), "min_s": xs[0], "p50_s": q(0.5), "p95_s": q(0.95),
                "max_s": xs[-1]}

    def summaries(self) -> dict[str, dict[str, float]]:
        return {k: self.summary(k) for k in self.keys()}
