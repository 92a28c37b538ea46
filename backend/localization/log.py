"""What a plan has received so far: the encoder log (telemetry at 500 Hz), detector events and
PSD readings, with the look-ups the estimators need (head angle at a past instant).

Time bases. Readings carry the detector's sample time ``t_sample_s`` and events its decision
time ``t_detector_s``; on the simulator these share the host clock. ``TimeBase`` says which
stamp an estimator trusts: ``"sample"`` (detector stamps on a synchronised clock) or
``"arrival"`` (host arrival time minus an estimated latency, for a detector without a usable
clock; the thesis's situation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

TimeBase = Literal["sample", "arrival"]


@dataclass
class ArrivalLog:
    """Accumulates ``Arrivals`` answers. Telemetry must be on for angle look-ups."""

    t_s: list[float] = field(default_factory=list)
    theta_rad: list[float] = field(default_factory=list)
    events: list = field(default_factory=list)
    readings: list = field(default_factory=list)
    notices: list = field(default_factory=list)
    now_s: float = 0.0

    def add(self, arrivals) -> None:
        if arrivals is None:
            return
        self.now_s = max(self.now_s, arrivals.t_s)
        for s in arrivals.telemetry:
            self.t_s.append(s.t_s)
            self.theta_rad.append(s.theta_rad)
        self.events += arrivals.events
        self.readings += arrivals.readings
        self.notices += arrivals.notices

    # ---- angle log -------------------------------------------------------------------------
    def theta_at(self, t_query_s):
        """Encoder angle at past instants, linear between 2 ms samples, clamped at the ends."""
        if not self.t_s:
            raise ValueError("no telemetry logged: the plan must keep telemetry on")
        return np.interp(np.asarray(t_query_s, dtype=float), np.asarray(self.t_s), np.asarray(self.theta_rad))

    @property
    def theta_now_rad(self) -> float:
        return self.theta_rad[-1]

    # ---- detector ----------------------------------------------------------------------------
    def events_since(self, t_arrival_s: float, kind: str | None = None) -> list:
        return [e for e in self.events if e.t_arrival_s >= t_arrival_s and (kind is None or e.kind == kind)]

    def on_readings(self, t0_s: float, t1_s: float, timebase: TimeBase = "sample",
                    latency_s: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t_est, h_mm, v_mm) of on-PSD readings whose estimated sample time is in [t0, t1]."""
        rows = [(self.reading_time_s(r, timebase, latency_s), r.h_mm, r.v_mm) for r in self.readings if r.on]
        arr = np.array([r for r in rows if t0_s <= r[0] <= t1_s], dtype=float).reshape(-1, 3)
        return arr[:, 0], arr[:, 1], arr[:, 2]

    @staticmethod
    def reading_time_s(reading, timebase: TimeBase = "sample", latency_s: float = 0.0) -> float:
        return reading.t_sample_s if timebase == "sample" else reading.t_arrival_s - latency_s

    def last_reading_arrival_s(self) -> float:
        return self.readings[-1].t_arrival_s if self.readings else -np.inf
