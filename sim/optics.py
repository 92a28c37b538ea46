"""Detector optics: where the swept beam hits the 2-axis PSD, beam entry/exit events, M1 modulation.

Floor frame (thesis §1.3, Figure 2.1): x_m, y_m horizontal, z up, origin on the rotation axis at
head height. The beam leaves at azimuth alpha = theta_head + heading in the laser plane z = 0,
tilted by R_y(tilt_about_y) R_x(tilt_about_x): to first order the beam rises by r*tilt_x along +y
and drops by r*tilt_y along +x. The PSD centre is at distance L, bearing phi, ``centre_height_mm``
above z = 0, its face tangential to the scan circle (§1.3) or yawed by psi about the vertical.
h runs along the face towards increasing bearing, v up. The exact ray-plane intersection is

    h = L cos(psi) tan(delta - psi) + L sin(psi),   v = r s(alpha) - centre_height,   delta = alpha - phi,

r = L cos(psi) / cos(delta - psi) the horizontal range of the hit, s the plane's slope along the beam:
h = L tan(delta) for psi = 0, stretched by 1/cos(psi) near the centre for a yawed face.

Spot-on criterion (our choice): the spot is on the PSD while the beam *centre* hits the active area
from the front, |h| <= width/2 and |v| <= height/2. ``spot_power_fraction`` gives the soft-edge
overlap of a Gaussian spot; it does not enter the on/off decision.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtr

ADC_RATE_HZ = 95_000.0  # §5.1: the detector's ADC; Nyquist limit 47.5 kHz
_BISECTION_STEPS = 60
_JITTER_KINDS = ("gaussian", "uniform")


@dataclass(frozen=True)
class PSDGeometry:
    """Active area of the position sensitive device, 20 mm x 20 mm (thesis §5.1, b_PSD)."""

    width_mm: float = 20.0
    height_mm: float = 20.0


@dataclass(frozen=True)
class LaserParams:
    """Transmitter optics: mounting heading of the head angle and tilt of the swept laser plane."""

    heading_rad: float = 0.0
    tilt_about_x_rad: float = 0.0
    tilt_about_y_rad: float = 0.0


@dataclass(frozen=True)
class Detector:
    """One detector unit: pose, PSD, spot, noise and timing (thesis §1.3, §5.1, §6.2, Table 6.3).

    ``min_dwell_s``: the beam must stay on the PSD this long before an entry is reported (the
    ~50 ms of Table 6.3). ``detection_latency_s`` + ``communication_latency_s`` (50 ms + 100 ms,
    §6.2) delay every event and reading on its way to the transmitter, plus a seeded jitter:
    ``latency_jitter_s`` is the standard deviation ("gaussian") or half-width ("uniform").
    Readings are sampled at ``reading_rate_hz`` with Gaussian noise ``noise_h_mm``/``noise_v_mm``.
    """

    distance_m: float
    bearing_rad: float
    yaw_rad: float = 0.0
    centre_height_mm: float = 0.0
    psd: PSDGeometry = field(default_factory=PSDGeometry)
    spot_diameter_mm: float = 3.0
    noise_h_mm: float = 0.01
    noise_v_mm: float = 0.01
    min_dwell_s: float = 0.050
    detection_latency_s: float = 0.050
    communication_latency_s: float = 0.100
    latency_jitter_s: float = 0.005
    jitter_kind: str = "gaussian"
    reading_rate_hz: float = 100.0

    def __post_init__(self) -> None:
        timing = (self.min_dwell_s, self.detection_latency_s, self.communication_latency_s, self.latency_jitter_s)
        if not (self.distance_m > 0 and abs(self.yaw_rad) < math.pi / 2 and self.reading_rate_hz > 0
                and min(timing) >= 0 and self.jitter_kind in _JITTER_KINDS):
            raise ValueError(f"invalid detector: need distance_m > 0, |yaw_rad| < pi/2, reading_rate_hz > 0, "
                             f"dwell/latencies/jitter >= 0, jitter_kind in {_JITTER_KINDS}; got {self}")

    @property
    def total_latency_s(self) -> float:
        return self.detection_latency_s + self.communication_latency_s


@dataclass(frozen=True)
class BeamEvent:
    """A beam entry or exit as the transmitter receives it (thesis §5.1, method M2).

    ``t_true_s``: the beam centre physically crosses the PSD edge. ``t_detector_s``: the detector
    decides (entry: t_true + min_dwell; exit: t_true). ``t_arrival_s``: the message reaches the
    transmitter (t_detector + detection + communication latency + jitter, FIFO). ``h_mm``/``v_mm``:
    the noisy PSD reading at t_detector (entry) or at the crossing, the last on-PSD spot (exit).
    """

    kind: str
    t_true_s: float
    t_detector_s: float
    t_arrival_s: float
    h_mm: float
    v_mm: float
    f_hz: float = math.nan  # M1: modulation frequency the detector counted at t_detector (nan: not measured)
    detector: int = 0  # which of the world's detectors (sim.world slot index) saw it


@dataclass(frozen=True)
class PSDReading:
    """One sampled PSD position; h/v are NaN while the spot is off the PSD."""

    t_sample_s: float
    t_arrival_s: float
    h_mm: float
    v_mm: float
    on: bool
    detector: int = 0  # which of the world's detectors (sim.world slot index) sampled it


# ---------------------------------------------------------------------------------------- geometry


def _plane_slope(alpha_rad: np.ndarray, laser: LaserParams) -> np.ndarray:
    """Rise of the laser plane per horizontal metre along azimuth alpha (normal R_y R_x e_z)."""
    ax, ay = laser.tilt_about_x_rad, laser.tilt_about_y_rad
    n_x, n_y, n_z = math.cos(ax) * math.sin(ay), -math.sin(ax), math.cos(ax) * math.cos(ay)
    return -(n_x * np.cos(alpha_rad) + n_y * np.sin(alpha_rad)) / n_z


def spot_on_psd(theta_head_rad, detector: Detector, laser: LaserParams | None = None):
    """PSD position (h_mm, v_mm) of the beam centre and whether it is on the active area.

    Exact ray-plane intersection (module docstring); vectorised over ``theta_head_rad``. A beam
    pointing away from the face gives NaN positions and on=False. Scalars in, scalars out.
    """
    laser = laser or LaserParams()
    theta = np.asarray(theta_head_rad, dtype=float)
    alpha = theta + laser.heading_rad
    rel = alpha - (detector.bearing_rad + detector.yaw_rad)
    cos_rel = np.cos(rel)
    front = cos_rel > 1e-12
    length_m, yaw = detector.distance_m, detector.yaw_rad
    with np.errstate(divide="ignore", invalid="ignore"):
        range_m = np.where(front, length_m * math.cos(yaw) / cos_rel, np.nan)
    h_mm = 1000.0 * (range_m * np.sin(rel) + length_m * math.sin(yaw))
    v_mm = 1000.0 * range_m * _plane_slope(alpha, laser) - detector.centre_height_mm
    with np.errstate(invalid="ignore"):
        half_w, half_h = detector.psd.width_mm / 2, detector.psd.height_mm / 2
        on = front & (np.abs(h_mm) <= half_w) & (np.abs(v_mm) <= half_h)
    if theta.ndim == 0:
        return float(h_mm), float(v_mm), bool(on)
    return h_mm, v_mm, on


def spot_power_fraction(h_mm, v_mm, detector: Detector):
    """Fraction of a Gaussian spot's power on the PSD; separable, so exact for a rectangle.

    The 1/e^2 diameter D gives sigma = D/4 per axis. NaN positions (beam missing) give 0.
    """
    sigma_mm = detector.spot_diameter_mm / 4.0
    h, v = np.asarray(h_mm, dtype=float), np.asarray(v_mm, dtype=float)
    half_w, half_h = detector.psd.width_mm / 2, detector.psd.height_mm / 2
    fh = ndtr((half_w - h) / sigma_mm) - ndtr((-half_w - h) / sigma_mm)
    fv = ndtr((half_h - v) / sigma_mm) - ndtr((-half_h - v) / sigma_mm)
    return np.nan_to_num(fh * fv, nan=0.0)


def _is_on(theta_rad, detector: Detector, laser: LaserParams) -> np.ndarray:
    return np.asarray(spot_on_psd(np.asarray(theta_rad, dtype=float), detector, laser)[2])


def _theta_at(t_query_s, t_s: np.ndarray, theta_rad: np.ndarray) -> np.ndarray:
    """Head angle at times inside the sampled span, linear between samples."""
    tq = np.asarray(t_query_s, dtype=float)
    if t_s.size == 1:
        return np.full(tq.shape, theta_rad[0])
    j = np.clip(np.searchsorted(t_s, tq, side="left"), 1, t_s.size - 1)
    return theta_rad[j - 1] + (tq - t_s[j - 1]) * ((theta_rad[j] - theta_rad[j - 1]) / (t_s[j] - t_s[j - 1]))


def _crossing_time_s(t0_s, t1_s, th0_rad, th1_rad, detector: Detector, laser: LaserParams):
    """First instant in (t0, t1] at which the on-state differs from that at t0, by bisection.

    The head angle is taken linear between the samples; vectorised over brackets.
    """
    t0, t1, th0, th1 = (np.asarray(a, dtype=float) for a in (t0_s, t1_s, th0_rad, th1_rad))
    if t0.size == 0:
        return t0
    on0 = _is_on(th0, detector, laser)
    lo, hi = np.zeros_like(t0), np.ones_like(t0)
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        same = _is_on(th0 + mid * (th1 - th0), detector, laser) == on0
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    return t0 + hi * (t1 - t0)


# ------------------------------------------------------------------------------------------ events


def _streams(seed: int) -> list[np.random.Generator]:
    """Independent seeded streams: event jitter, event noise, reading jitter, reading noise."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]


def _jitter_s(rng: np.random.Generator, detector: Detector, n: int) -> np.ndarray:
    if detector.jitter_kind == "gaussian":
        return detector.latency_jitter_s * rng.standard_normal(n)
    return detector.latency_jitter_s * (2.0 * rng.random(n) - 1.0)


def _arrival_s(t_detector_s, jitter_s, detector: Detector, last_arrival_s: float) -> np.ndarray:
    """Causal (total latency >= 0) and FIFO (no overtaking on the serial link) arrival times."""
    t_det = np.asarray(t_detector_s, dtype=float)
    arrival = t_det + np.maximum(detector.total_latency_s + jitter_s, 0.0)
    return np.maximum.accumulate(np.maximum(arrival, last_arrival_s)) if arrival.size else arrival


def _noisy(rng: np.random.Generator, detector: Detector, h_mm, v_mm):
    h, v = np.asarray(h_mm, dtype=float), np.asarray(v_mm, dtype=float)
    noise = rng.standard_normal((h.size, 2))
    return h + detector.noise_h_mm * noise[:, 0], v + detector.noise_v_mm * noise[:, 1]


def beam_events(t_s, theta_head_rad, detector: Detector, laser: LaserParams | None = None,
                seed: int = 0) -> list[BeamEvent]:
    """All entry/exit events of a sampled head trajectory, batch version of ``DetectorSim``.

    An on-interval [t_in, t_out) raises an entry at t_in + min_dwell if the spot is still on then
    (and the record reaches that time), and an exit at t_out if an entry was raised. A spot on the
    PSD at the first sample is taken to have entered at t_s[0]. Deterministic given ``seed``.
    """
    laser = laser or LaserParams()
    t, th = np.asarray(t_s, dtype=float), np.asarray(theta_head_rad, dtype=float)
    if t.ndim != 1 or t.shape != th.shape or t.size == 0 or np.any(np.diff(t) <= 0):
        raise ValueError("t_s and theta_head_rad must be equal-length 1-D arrays, t_s increasing")
    on = _is_on(th, detector, laser)
    k = np.flatnonzero(on[1:] != on[:-1])
    t_cross = _crossing_time_s(t[k], t[k + 1], th[k], th[k + 1], detector, laser)
    rising = on[k + 1]
    starts = np.concatenate([t[:1] if on[0] else [], t_cross[rising]])
    stops = np.concatenate([t_cross[~rising], [np.inf] if on[-1] else []])
    t_entry = starts + detector.min_dwell_s
    raised = t_entry <= np.minimum(stops, t[-1])

    rows: list[tuple[str, float, float]] = []  # (kind, t_true, t_detector)
    for start, entry, stop in zip(starts[raised], t_entry[raised], stops[raised], strict=True):
        rows.append(("entry", start, entry))
        if np.isfinite(stop):
            rows.append(("exit", stop, stop))
    kinds = [r[0] for r in rows]
    t_true_a, t_det_a = (np.array([r[i] for r in rows], dtype=float) for i in (1, 2))
    t_read = np.where(np.array(kinds) == "entry", t_det_a, t_true_a) if kinds else t_det_a
    h_mm, v_mm, _ = spot_on_psd(_theta_at(t_read, t, th), detector, laser)
    jitter_rng, noise_rng, _, _ = _streams(seed)
    arrival = _arrival_s(t_det_a, _jitter_s(jitter_rng, detector, t_det_a.size), detector, -np.inf)
    h_mm, v_mm = _noisy(noise_rng, detector, h_mm, v_mm)
    return [BeamEvent(kd, float(a), float(b), float(c), float(d), float(e))
            for kd, a, b, c, d, e in zip(kinds, t_true_a, t_det_a, arrival, h_mm, v_mm, strict=True)]


@dataclass(frozen=True)
class DetectorOutput:
    """What the transmitter has received by the latest time: new events and the newest reading."""

    events: list[BeamEvent]
    reading: PSDReading | None
    readings: list[PSDReading] = field(default_factory=list)  # every reading arrived since the last call


class DetectorSim:
    """Incremental detector: feed (t_s, theta_head_rad) samples, get what has arrived by then.

    Pure apart from its own state: no clock, no I/O; the same seed and samples give the same
    output, and the events equal those of ``beam_events`` on the concatenated samples.
    Readings are sampled at t_first + n / reading_rate_hz and delayed like events.
    """

    def __init__(self, detector: Detector, laser: LaserParams | None = None, seed: int = 0,
                 modulation: Modulation | None = None, disturbance=None) -> None:
        self.detector, self.laser = detector, laser or LaserParams()
        # floor disturbance (sim/floor.py): ``apply(t_s, h_mm, v_mm) -> (h_mm, v_mm)`` on the sampled
        # readings, before the PSD noise; beam events keep the undisturbed geometry (their timing is
        # what matters, and the floor moves the spot by < 0.1 mm on the 20 mm PSD)
        self.disturbance = disturbance
        self.modulation = modulation  # M1 (§5.1): frequency counted with every event when set
        self._freq_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,)))
        self._ev_jitter, self._ev_noise, self._rd_jitter, self._rd_noise = _streams(seed)
        self._t_prev: float | None = None
        self._th_prev = 0.0
        self._t_enter: float | None = None  # start of the current on-interval, None while off
        self._raised = False
        self._events: deque[BeamEvent] = deque()
        self._readings: deque[PSDReading] = deque()
        self._last_event_arrival_s = -np.inf
        self._last_reading_arrival_s = -np.inf
        self._reading_index = 0
        self._t_origin_s = 0.0
        self._now_s = -np.inf
        self.latest_reading: PSDReading | None = None

    def step(self, t_s, theta_head_rad) -> DetectorOutput:
        """Advance through the given samples (scalar or 1-D block, increasing times)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        th = np.atleast_1d(np.asarray(theta_head_rad, dtype=float))
        if t.shape != th.shape or t.ndim != 1:
            raise ValueError("t_s and theta_head_rad must have the same 1-D shape")
        if t.size == 0:
            return self.poll(self._now_s)
        if self._t_prev is None:
            self._t_prev, self._th_prev, self._t_origin_s = float(t[0]), float(th[0]), float(t[0])
            self._t_enter = float(t[0]) if _is_on(th[0], self.detector, self.laser) else None
            t, th = t[1:], th[1:]
        tt, thh = np.concatenate([[self._t_prev], t]), np.concatenate([[self._th_prev], th])
        if np.any(np.diff(tt) <= 0):
            raise ValueError("sample times must be strictly increasing")
        on = np.concatenate([[self._t_enter is not None], _is_on(th, self.detector, self.laser)])
        k = np.flatnonzero(on[1:] != on[:-1])
        t_cross = _crossing_time_s(tt[k], tt[k + 1], thh[k], thh[k + 1], self.detector, self.laser)
        for kk, tc in zip(k, t_cross, strict=True):
            if on[kk + 1]:
                self._t_enter, self._raised = float(tc), False
                continue
            self._try_raise(float(tc), tt, thh)
            if self._raised:
                self._emit("exit", float(tc), float(tc), _theta_at(tc, tt, thh))
            self._t_enter = None
        self._try_raise(float(tt[-1]), tt, thh)
        self._sample_readings(tt, thh)
        self._t_prev, self._th_prev = float(tt[-1]), float(thh[-1])
        return self.poll(self._t_prev)

    def poll(self, t_s: float) -> DetectorOutput:
        """Deliver what has arrived by ``t_s`` without new samples (e.g. after the last one)."""
        self._now_s = max(self._now_s, float(t_s))
        events = []
        while self._events and self._events[0].t_arrival_s <= self._now_s:
            events.append(self._events.popleft())
        readings = []
        while self._readings and self._readings[0].t_arrival_s <= self._now_s:
            self.latest_reading = self._readings.popleft()
            readings.append(self.latest_reading)
        return DetectorOutput(events, self.latest_reading, readings)

    def _try_raise(self, limit_s: float, tt: np.ndarray, thh: np.ndarray) -> None:
        if self._t_enter is None or self._raised or self._t_enter + self.detector.min_dwell_s > limit_s:
            return
        t_det = self._t_enter + self.detector.min_dwell_s
        self._raised = True
        self._emit("entry", self._t_enter, t_det, _theta_at(t_det, tt, thh))

    def _emit(self, kind: str, t_true_s: float, t_det_s: float, theta_rad: float) -> None:
        jitter = _jitter_s(self._ev_jitter, self.detector, 1)
        arrival = float(_arrival_s([t_det_s], jitter, self.detector, self._last_event_arrival_s)[0])
        self._last_event_arrival_s = arrival
        h_mm, v_mm, _ = spot_on_psd(np.reshape(theta_rad, 1), self.detector, self.laser)
        h_mm, v_mm = _noisy(self._ev_noise, self.detector, h_mm, v_mm)
        f_hz = math.nan
        if self.modulation is not None:
            f_hz = float(measured_frequency_hz(np.reshape(theta_rad, 1), self.modulation, self._freq_rng)[0])
        self._events.append(BeamEvent(kind, t_true_s, t_det_s, arrival, float(h_mm[0]), float(v_mm[0]), f_hz))

    def _sample_readings(self, tt: np.ndarray, thh: np.ndarray) -> None:
        period_s = 1.0 / self.detector.reading_rate_hz
        n_last = math.floor((tt[-1] - self._t_origin_s) / period_s + 1e-9)
        n = np.arange(self._reading_index, n_last + 1)
        if n.size == 0:
            return
        self._reading_index = n_last + 1
        t_r = self._t_origin_s + n * period_s
        h_mm, v_mm, on = spot_on_psd(_theta_at(t_r, tt, thh), self.detector, self.laser)
        if self.disturbance is not None:
            h_mm, v_mm = self.disturbance.apply(t_r, h_mm, v_mm)
            psd = self.detector.psd
            with np.errstate(invalid="ignore"):
                on = on & (np.abs(h_mm) <= psd.width_mm / 2) & (np.abs(v_mm) <= psd.height_mm / 2)
        h_mm, v_mm = _noisy(self._rd_noise, self.detector, h_mm, v_mm)
        h_mm, v_mm = np.where(on, h_mm, np.nan), np.where(on, v_mm, np.nan)
        jitter = _jitter_s(self._rd_jitter, self.detector, t_r.size)
        arrival = _arrival_s(t_r, jitter, self.detector, self._last_reading_arrival_s)
        self._last_reading_arrival_s = float(arrival[-1])
        for row in zip(t_r, arrival, h_mm, v_mm, on, strict=True):
            self._readings.append(PSDReading(*(float(x) for x in row[:4]), bool(row[4])))


# ------------------------------------------------------------------------------- M1 modulation


@dataclass(frozen=True)
class Modulation:
    """Method M1 (thesis §1.4, §5.1, §6.2): laser modulation f(theta) = f0 + k * theta.

    theta is the head angle wrapped to [0, 2 pi). The detector counts rising edges during
    ``gate_time_s`` (quantization 1 / gate) and may add Gaussian ``noise_hz``. f must stay below
    the Nyquist limit of the detector ADC (47.5 kHz for 95 kHz, §5.1) over the whole turn.
    """

    f0_hz: float = 10_000.0
    k_hz_per_rad: float = 5_000.0
    gate_time_s: float = 0.010
    noise_hz: float = 0.0
    adc_rate_hz: float = ADC_RATE_HZ

    def __post_init__(self) -> None:
        f_max_hz = self.f0_hz + self.k_hz_per_rad * 2 * math.pi
        if not (self.f0_hz > 0 and self.k_hz_per_rad > 0 and self.gate_time_s > 0):
            raise ValueError("f0_hz, k_hz_per_rad and gate_time_s must be positive")
        if f_max_hz >= self.adc_rate_hz / 2:
            raise ValueError(f"f(2 pi) = {f_max_hz:.0f} Hz is above the Nyquist limit "
                             f"{self.adc_rate_hz / 2:.0f} Hz")


def modulation_frequency_hz(theta_rad, modulation: Modulation):
    """f(theta) = f0 + k * (theta mod 2 pi), the frequency the transmitter sets (M1)."""
    return modulation.f0_hz + modulation.k_hz_per_rad * np.mod(theta_rad, 2 * math.pi)


def measured_frequency_hz(theta_rad, modulation: Modulation, rng: np.random.Generator):
    """Edge-counting estimate: floor(f T + u) / T with a random gate phase u ~ U[0, 1).

    Unbiased, error below 1/T per gate (§6.2: the STM32 timer counts rising edges). ``theta_rad``
    is the mean head angle during the gate: counting integrates the frequency over the gate.
    """
    f_hz = np.asarray(modulation_frequency_hz(theta_rad, modulation), dtype=float)
    counts = np.floor(f_hz * modulation.gate_time_s + rng.random(f_hz.shape))
    return counts / modulation.gate_time_s + modulation.noise_hz * rng.standard_normal(f_hz.shape)


def theta_from_frequency(f_hz, modulation: Modulation):
    """Inverse of ``modulation_frequency_hz``: theta in [0, 2 pi) (for in-range f)."""
    return (np.asarray(f_hz, dtype=float) - modulation.f0_hz) / modulation.k_hz_per_rad


def angle_resolution_rad(modulation: Modulation) -> float:
    """Angle step of one count: 1 / (gate_time * k)."""
    return 1.0 / (modulation.gate_time_s * modulation.k_hz_per_rad)


# ----------------------------------------------------------------------------- localization help


def floor_position_m(distance_m, bearing_rad):
    """Floor (x_m, y_m) of a detector at (L, bearing) from the rotation axis."""
    return distance_m * np.cos(bearing_rad), distance_m * np.sin(bearing_rad)


def polar_position(x_m, y_m):
    """(distance_m, bearing_rad) of a floor point, the inverse of ``floor_position_m``."""
    return np.hypot(x_m, y_m), np.arctan2(y_m, x_m)


def psd_half_angle_rad(distance_m, width_mm: float = 20.0):
    """Half the angle the PSD subtends at distance L: atan((b/2) / L), tangential PSD.

    Deviation: thesis eq 5.2 writes atan(2 b / L); the ray geometry gives atan(b / (2 L)).
    """
    return np.arctan(width_mm / 2000.0 / np.asarray(distance_m, dtype=float))


def sweep_time_s(distance_m, omega_rad_s, width_mm: float = 20.0):
    """Time the beam centre needs to cross the PSD at head speed omega (thesis eq 5.1).

    Exact 2 atan(b / 2L) / omega; eq 5.1's b / (omega L) is its small-angle limit.
    """
    return 2.0 * psd_half_angle_rad(distance_m, width_mm) / np.asarray(omega_rad_s, dtype=float)


def max_head_speed_rad_s(distance_m, t_sweep_s: float = 0.050, width_mm: float = 20.0):
    """omega_H_MAX of eq 5.1 (Table 6.3): fastest sweep that keeps the beam on for t_sweep_s."""
    return 2.0 * psd_half_angle_rad(distance_m, width_mm) / t_sweep_s
