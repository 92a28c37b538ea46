"""Disturbances of a real floor on the PSD readings: air turbulence, vibration, laser drift, PSD
transfer errors and mast tilt. Pure and seeded; each part is switchable (``None`` = off) and the
parts compose, like the drive effects of sim/effects.py. Time is passed in.

Sources and models (docs/measurement.md has the numbers of each preset):

* ``Turbulence``: beam wander of a collimated Gaussian beam, radial variance
      <r_c^2> = 2.42 C_n^2 L^3 W0^(-1/3)          (Andrews & Phillips, *Laser Beam Propagation
  through Random Media*, 2nd ed., eq. 6.75, collimated beam, weak turbulence, W0 << outer scale).
  The two axes h and v get half of it each. In time the wander is an Ornstein-Uhlenbeck process
  with correlation time ``correlation_time_s`` (exponential autocorrelation; Taylor's frozen
  turbulence carried across the beam by the air speed gives tens to hundreds of ms indoors).
  With W0 = 1.5 mm (the 3 mm 1/e^2 spot of sim/optics.py) and C_n^2 = 1e-13 m^-2/3 the radial rms
  at 10 m is 0.046 mm (0.033 mm per axis): the issue's "about 0.05 mm at 10 m".
* ``Vibration``: a few tones plus broadband (white at the reading rate) on the detector (its
  displacement moves the PSD: v falls when the PSD rises) and an angular vibration of the
  transmitter (the beam moves by L * angle). Random phases per placement.
* ``Drift``: the laser plane's height: warm-up creep A (1 - exp(-(t - t_on)/tau)), a steady rate and
  a random walk (on a 1 s grid, linear between), one process for the whole job (all placements).
* ``PSDTransfer``: a scale error (one draw per detector, N(0, scale_sigma)) and a cubic
  non-linearity towards the edge, ``nonlinearity_at_edge_mm`` at |v| = half the PSD height.
* ``MastTilt``: the detector's foot on uneven ground tilts the mast by beta (two axes,
  N(0, tilt_sigma_rad) each, per placement): the PSD centre drops by mast (1 - cos beta) and the
  tilted face stretches v by 1 / cos(beta_v) (cosine error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

BEAM_RADIUS_M = 1.5e-3  # W0: half the 3 mm 1/e^2 spot diameter of sim.optics.Detector


@dataclass(frozen=True)
class Turbulence:
    cn2_m_23: float  # refractive-index structure constant C_n^2, m^(-2/3)
    beam_radius_m: float = BEAM_RADIUS_M
    correlation_time_s: float = 0.3

    def radial_variance_mm2(self, distance_m) -> np.ndarray:
        """<r_c^2> = 2.42 C_n^2 L^3 W0^(-1/3) (in mm^2); each axis gets half."""
        length = np.asarray(distance_m, float)
        return 2.42 * self.cn2_m_23 * length**3 * self.beam_radius_m ** (-1.0 / 3.0) * 1e6


@dataclass(frozen=True)
class Vibration:
    detector_tones_hz: tuple[float, ...] = (11.0, 17.0, 26.0)
    detector_tone_rms_mm: float = 0.0  # all tones together, vertical; horizontal gets half
    detector_broadband_rms_mm: float = 0.0
    transmitter_rms_rad: float = 0.0  # angular, vertical plane; tones at 0.7 x the detector's
    horizontal_ratio: float = 0.5


@dataclass(frozen=True)
class Drift:
    warmup_mm: float = 0.0  # total warm-up rise (sign drawn per floor seed)
    warmup_tau_s: float = 150.0
    rate_mm_per_s: float = 0.0  # steady creep (sign drawn per floor seed)
    random_walk_mm_per_sqrt_s: float = 0.0
    switched_on_s: float = 0.0  # world time at which the transmitter was switched on


@dataclass(frozen=True)
class PSDTransfer:
    scale_sigma: float = 0.0  # relative
    nonlinearity_at_edge_mm: float = 0.0
    half_height_mm: float = 10.0


@dataclass(frozen=True)
class MastTilt:
    tilt_sigma_rad: float = 0.0
    mast_mm: float = 1000.0


@dataclass(frozen=True)
class Floor:
    name: str = "custom"
    turbulence: Turbulence | None = None
    vibration: Vibration | None = None
    drift: Drift | None = None
    psd: PSDTransfer | None = None
    tilt: MastTilt | None = None

    @property
    def parts(self) -> tuple:
        return tuple(p for p in (self.turbulence, self.vibration, self.drift, self.psd, self.tilt) if p is not None)


UM_PER_MIN = 1e-3 / 60.0  # mm/s
PRESETS: dict[str, Floor] = {
    "clean": Floor("clean"),
    "workshop": Floor(
        "workshop", Turbulence(1e-14), Vibration(detector_tone_rms_mm=0.0008, detector_broadband_rms_mm=0.0006,
                                                 transmitter_rms_rad=0.05e-6),
        Drift(warmup_mm=0.03, warmup_tau_s=120.0, rate_mm_per_s=1.0 * UM_PER_MIN, random_walk_mm_per_sqrt_s=3e-5),
        PSDTransfer(scale_sigma=0.002, nonlinearity_at_edge_mm=0.005), MastTilt(tilt_sigma_rad=0.001)),
    "factory": Floor(
        "factory", Turbulence(1e-13), Vibration(detector_tone_rms_mm=0.004, detector_broadband_rms_mm=0.003,
                                                transmitter_rms_rad=0.2e-6),
        Drift(warmup_mm=0.15, warmup_tau_s=150.0, rate_mm_per_s=2.0 * UM_PER_MIN, random_walk_mm_per_sqrt_s=1e-4),
        PSDTransfer(scale_sigma=0.003, nonlinearity_at_edge_mm=0.01), MastTilt(tilt_sigma_rad=0.002)),
}
FLOOR_NAMES = tuple(PRESETS)


def floor_preset(name: str, **drift_overrides) -> Floor:
    """A preset by name; ``drift_overrides`` replace Drift fields (e.g. switched_on_s)."""
    if name not in PRESETS:
        raise ValueError(f"unknown floor preset {name!r}: use one of {', '.join(FLOOR_NAMES)}")
    floor = PRESETS[name]
    if drift_overrides and floor.drift is not None:
        from dataclasses import replace

        floor = replace(floor, drift=replace(floor.drift, **drift_overrides))
    return floor


# ------------------------------------------------------------------------------------ processes


def ou_step(x: np.ndarray, dt_s, tau_s: float, sigma: float, xi: np.ndarray) -> np.ndarray:
    """Exact Ornstein-Uhlenbeck transition over dt: stationary std sigma, correlation time tau."""
    a = np.exp(-np.asarray(dt_s, float) / tau_s)
    return x * a + sigma * np.sqrt(1.0 - a * a) * xi


class DriftProcess:
    """Laser-plane height over the whole job, mm: warm-up creep + steady rate + random walk."""

    GRID_S = 1.0

    def __init__(self, drift: Drift, seed: int):
        self.drift = drift
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(11,)))
        self.sign_warmup, self.sign_rate = (float(s) for s in rng.choice([-1.0, 1.0], 2))
        self._rng = rng
        self._walk = np.zeros(1)  # walk at t_on + k * GRID_S

    def _extend(self, k_max: int) -> None:
        if k_max >= self._walk.size:
            n = k_max + 1 - self._walk.size
            steps = self.drift.random_walk_mm_per_sqrt_s * math.sqrt(self.GRID_S) * self._rng.standard_normal(n)
            self._walk = np.concatenate([self._walk, self._walk[-1] + np.cumsum(steps)])

    def height_mm(self, t_s) -> np.ndarray:
        d = self.drift
        age = np.maximum(np.asarray(t_s, float) - d.switched_on_s, 0.0)
        h = self.sign_warmup * d.warmup_mm * (1.0 - np.exp(-age / d.warmup_tau_s))
        h = h + self.sign_rate * d.rate_mm_per_s * age
        if d.random_walk_mm_per_sqrt_s:
            g = age / self.GRID_S
            self._extend(int(np.max(g, initial=0.0)) + 1)
            h = h + np.interp(g, np.arange(self._walk.size), self._walk)
        return h


class FloorSim:
    """The floor of one world: the job-wide drift and the detector's PSD transfer (seeded once),
    plus one ``PlacementDisturbance`` per detector placement."""

    def __init__(self, floor: Floor, seed: int = 0):
        self.floor = floor
        self.seed = seed
        self.drift = DriftProcess(floor.drift, seed) if floor.drift is not None else None
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(12,)))
        psd = floor.psd
        self.scale_error = float(psd.scale_sigma * rng.standard_normal()) if psd is not None else 0.0

    def placement(self, distance_m: float, index: int) -> PlacementDisturbance:
        return PlacementDisturbance(self, distance_m, np.random.SeedSequence(self.seed, spawn_key=(13, index)))

    def psd_transfer(self, h_mm, v_mm):
        """What the PSD reports for a true spot position (scale error, cubic edge non-linearity)."""
        h, v = np.asarray(h_mm, float), np.asarray(v_mm, float)
        psd = self.floor.psd
        if psd is None:
            return h, v
        k = psd.nonlinearity_at_edge_mm / psd.half_height_mm**3
        return h * (1 + self.scale_error) + k * h**3, v * (1 + self.scale_error) + k * v**3


@dataclass
class PlacementDisturbance:
    """Offsets of the spot for one placement; ``apply`` must be called with increasing times."""

    floor_sim: FloorSim
    distance_m: float
    seed_seq: np.random.SeedSequence
    _state: np.ndarray = field(default_factory=lambda: np.zeros(2))
    _t_last: float | None = None

    def __post_init__(self):
        self._rng = np.random.default_rng(self.seed_seq)
        fl = self.floor_sim.floor
        vib = fl.vibration
        n_tones = len(vib.detector_tones_hz) if vib is not None else 0
        self._phases = self._rng.uniform(0, 2 * math.pi, (3, max(n_tones, 1)))
        tilt = fl.tilt
        self.tilt_rad = (tilt.tilt_sigma_rad * self._rng.standard_normal(2)) if tilt is not None else np.zeros(2)
        turb = fl.turbulence
        self.sigma_axis_mm = math.sqrt(float(turb.radial_variance_mm2(self.distance_m)) / 2) if turb else 0.0
        self._state = self.sigma_axis_mm * self._rng.standard_normal(2)  # stationary start

    def wander_mm(self, t_s: np.ndarray) -> np.ndarray:
        """(n, 2) wander in (h, v) at the given increasing times (OU, exact steps)."""
        turb = self.floor_sim.floor.turbulence
        out = np.zeros((t_s.size, 2))
        if turb is None:
            return out
        xi = self._rng.standard_normal((t_s.size, 2))
        t_prev = self._t_last if self._t_last is not None else (t_s[0] if t_s.size else 0.0)
        dt = np.maximum(np.diff(np.concatenate([[t_prev], t_s])), 0.0)
        a = np.exp(-dt / turb.correlation_time_s)
        if t_s.size > 1 and np.allclose(a, a[0], rtol=0, atol=1e-12):  # even steps: one linear filter
            b = self.sigma_axis_mm * math.sqrt(1.0 - a[0] ** 2)
            from scipy.signal import lfilter  # lazy: scipy.signal costs ~1 s of every simulator start

            out, _ = lfilter([b], [1.0, -a[0]], xi, axis=0, zi=(a[0] * self._state)[None, :])
        else:
            x = self._state
            for k in range(t_s.size):
                x = ou_step(x, dt[k], turb.correlation_time_s, self.sigma_axis_mm, xi[k])
                out[k] = x
        self._state = out[-1].copy() if t_s.size else self._state
        return out

    def vibration_mm(self, t_s: np.ndarray) -> np.ndarray:
        vib = self.floor_sim.floor.vibration
        out = np.zeros((t_s.size, 2))
        if vib is None or t_s.size == 0:
            return out
        f = np.asarray(vib.detector_tones_hz, float)
        amp = vib.detector_tone_rms_mm * math.sqrt(2.0 / max(f.size, 1))  # each tone's amplitude
        arg = 2 * math.pi * np.outer(t_s, f)
        det_v = amp * np.sin(arg + self._phases[0, : f.size]).sum(axis=1)
        det_h = vib.horizontal_ratio * amp * np.sin(arg + self._phases[1, : f.size]).sum(axis=1)
        det_v = det_v + vib.detector_broadband_rms_mm * self._rng.standard_normal(t_s.size)
        det_h = det_h + vib.horizontal_ratio * vib.detector_broadband_rms_mm * self._rng.standard_normal(t_s.size)
        tx_amp = vib.transmitter_rms_rad * math.sqrt(2.0 / max(f.size, 1)) * self.distance_m * 1000.0
        tx_v = tx_amp * np.sin(0.7 * arg + self._phases[2, : f.size]).sum(axis=1)
        out[:, 0], out[:, 1] = det_h, tx_v - det_v  # the PSD rising lowers the spot on it
        return out

    def tilt_offset_v_mm(self) -> float:
        tilt = self.floor_sim.floor.tilt
        if tilt is None:
            return 0.0
        beta = float(np.hypot(*self.tilt_rad))
        return tilt.mast_mm * (1.0 - math.cos(beta))  # the PSD centre is lower: v reads higher

    def apply(self, t_s, h_mm, v_mm):
        """Readings (h, v) at times t_s as the disturbed floor and PSD report them."""
        t = np.atleast_1d(np.asarray(t_s, float))
        h, v = np.asarray(h_mm, float).copy(), np.asarray(v_mm, float).copy()
        if t.size == 0:
            return h, v
        if self._t_last is not None and t[0] < self._t_last:
            raise ValueError("floor disturbance times must increase")
        off = self.wander_mm(t) + self.vibration_mm(t)
        self._t_last = float(t[-1])
        h = h + off[:, 0]
        v = v + off[:, 1] + self.tilt_offset_v_mm()
        if self.floor_sim.drift is not None:
            v = v + self.floor_sim.drift.height_mm(t)  # the laser plane rises: the spot rises
        v = v / math.cos(float(self.tilt_rad[1]))
        return self.floor_sim.psd_transfer(h, v)
