"""Start-up identification of the drive and its friction from a short experiment on the plant.

The thesis measured its friction once, on one rig (Fig 4.11 ramp, Fig 3.5c speed-voltage
curve), and the controllers assumed those figures. A rig whose friction or motor differs by
20 % then lands short of or beyond the target in the final approach (docs/controllers.md,
"Monte Carlo"). Here the controller measures its own plant at power-up, with the sensors the
firmware has (encoder only; the current is not needed), in about 2.5 s of head motion:

1. **Breakaway ramp** (Fig 4.11), per direction: from rest the voltage ramps at
   ``fast_ramp_v_per_s`` until the encoder moves, the head is stopped, and a second ramp at
   ``slow_ramp_v_per_s`` from 0.9 x that value refines it. The breakaway voltage is the
   command of the sample *before* the one at which the encoder first moved, plus half a ramp
   increment (motion began somewhere within that period).
2. **Voltage staircase** (Fig 3.5c), continuing in the same direction: ``levels_v``
   (descending), each held ``hold_s``. The steady speed of each level is the encoder slope
   over its last ``window_s``. On the levels at or above ``linear_above_v`` the speed curve is
   a line, w = K (V - f_k) (eq 3.9 with the kinetic level, Stribeck term negligible), fitted by
   least squares -> K (head rad/s per V) and f_k. A level at which the head stalls ends the
   staircase.
3. **Stall ramp** (the left end of Fig 3.5c): from the last level the voltage ramps down at
   ``stall_ramp_v_per_s`` until the head stops. The steady curve V(w) = w/K + F(w),
   F = f_k + (f_max - f_k) exp(-(w/w_s)^2) (eq 4.16), has its minimum at the stall voltage,
   and that minimum grows monotonically with w_s. A ramp stops below that minimum (the head lags
   it through the fold), so the same ramp is simulated on the reduced model and w_s is the
   root of V_stop,model(w_s) = V_stop,measured (brentq). The steady levels themselves say little about w_s: at
   the speeds where the head runs steadily the Stribeck term is below 1e-4 V.
4. **Time constant**: after the step from the first to the second level (both linear) the
   speed relaxes as w_1 + (w_0 - w_1) exp(-t/tau), so the position gained over the steady
   slope is theta(T) - theta(0) - w_1 T = tau (w_0 - w_1)(1 - exp(-T/tau)) -> tau (solved by
   fixed-point iteration; T = ``hold_s`` is >= 6 tau, so it converges in a few steps).

The result is a ``DriveIdentification`` the controllers take as an option
(``make_controller("best", model=ident)``). Pure: it steps the given Plant, reads no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.control.friction import FrictionEstimate
from sim.params import CONTROL_PERIOD_S


@dataclass(frozen=True)
class DriveIdentification:
    """Identified reduced model w' = (K (u - F(w) sgn w) - w) / tau at the head, friction in volts."""

    k_head_rad_s_per_v: float
    tau_s: float
    friction: FrictionEstimate  # breakaway_v is the mean of the two directions
    breakaway_pos_v: float
    breakaway_neg_v: float
    stall_v: tuple = field(default=(), compare=False)  # stall voltage per direction
    duration_s: float = 0.0  # plant time the experiment took
    levels: tuple = field(default=(), compare=False)  # (V, steady speed) pairs, for the report

    def breakaway_v(self, direction: float) -> float:
        return self.breakaway_pos_v if direction >= 0.0 else self.breakaway_neg_v


class _Recorder:
    """Steps the plant and keeps the encoder trace."""

    def __init__(self, plant):
        self.plant = plant
        self.theta = [plant.measure().theta_rad]
        self.u: list[float] = []

    def step(self, u: float) -> float:
        self.u.append(u)
        self.theta.append(self.plant.step(u).theta_rad)
        return self.theta[-1]

    def hold(self, u: float, n: int) -> None:
        for _ in range(n):
            self.step(u)


def _stop(rec: _Recorder, quiet_samples: int = 10, max_samples: int = 500) -> None:
    """Zero voltage until the encoder has not moved for ``quiet_samples`` samples."""
    still = 0
    for _ in range(max_samples):
        prev = rec.theta[-1]
        still = still + 1 if rec.step(0.0) == prev else 0
        if still >= quiet_samples:
            return


def _ramp(rec: _Recorder, direction: float, start_v: float, rate_v_per_s: float, v_max: float,
          dt_s: float) -> float:
    """Ramp from ``start_v`` until the encoder moves; returns the breakaway voltage estimate."""
    theta0 = rec.theta[-1]
    v = start_v
    while v <= v_max:
        if rec.step(direction * v) != theta0:
            # moved during this sample's period: the previous command did not move it
            dv = rate_v_per_s * dt_s
            return max(v - 0.5 * dv, 0.0)
        v += rate_v_per_s * dt_s
    raise RuntimeError(f"the head did not break away below {v_max} V")


def _stall_voltage(rec: _Recorder, direction: float, start_v: float, rate_v_per_s: float, dt_s: float) -> float:
    """Ramp down from ``start_v`` until the encoder stands still for 2 samples."""
    v = start_v
    still = 0
    while v > 0.0:
        prev = rec.theta[-1]
        still = still + 1 if rec.step(direction * v) == prev else 0
        if still >= 2:
            return v + 3.0 * rate_v_per_s * dt_s  # the command of the period in which it stopped
        v -= rate_v_per_s * dt_s
    return 0.0


def simulated_stall_voltage(w_s: float, k: float, tau: float, f_k: float, f_s: float, v0: float, w0: float,
                            rate_v_per_s: float, dt_s: float = CONTROL_PERIOD_S, substeps: int = 8) -> float:
    """Voltage at which the reduced model w' = (K (V - F(w)) - w)/tau, started at speed w0 and
    ramped down from v0 at ``rate_v_per_s`` (held per control period), comes to rest."""
    h = dt_s / substeps
    w, v = w0, v0
    delta = f_s - f_k
    while v > 0.0:
        for _ in range(substeps):
            r = w / w_s
            w += h * (k * (v - f_k - delta * math.exp(-r * r)) - w) / tau
            if w <= 0.0:
                return v
        v -= rate_v_per_s * dt_s
    return 0.0


def stribeck_velocity_from_stall(v_stall: float, k: float, tau: float, f_k: float, f_s: float, v0: float,
                                 w0: float, rate_v_per_s: float, dt_s: float = CONTROL_PERIOD_S) -> float | None:
    """w_s for which the model's stall ramp stops at the measured ``v_stall`` (brentq), or None.

    The stop voltage of a ramp is below the static minimum of V(w) (the head lags the ramp
    through the fold), so the ramp is simulated rather than inverted statically; the stop
    voltage grows monotonically with w_s."""
    from scipy.optimize import brentq

    if not f_k < v_stall < f_s:
        return None

    def g(ws: float) -> float:
        return simulated_stall_voltage(ws, k, tau, f_k, f_s, v0, w0, rate_v_per_s, dt_s) - v_stall

    lo, hi = 0.02, 3.0
    if not g(lo) < 0.0 < g(hi):
        return None
    return float(brentq(g, lo, hi, xtol=1e-4))


def identify_drive(plant, levels_v: tuple[float, ...] = (4.0, 2.5, 1.6, 1.2),
                   hold_s: float = 0.2, window_s: float = 0.06, linear_above_v: float = 2.0,
                   fast_ramp_v_per_s: float = 20.0, slow_ramp_v_per_s: float = 2.0,
                   stall_ramp_v_per_s: float = 1.0,
                   v_max: float | None = None, dt_s: float = CONTROL_PERIOD_S) -> DriveIdentification:
    """Run the start-up experiment (module docstring) on ``plant`` (at rest) and fit the model."""
    v_max = plant.rig.drive.supply_voltage_v if v_max is None else v_max
    rec = _Recorder(plant)
    n_hold = int(round(hold_s / dt_s))
    n_win = int(round(window_s / dt_s))
    breakaway = {}
    pts: list[tuple[float, float]] = []  # (V, steady speed) of every level, both directions
    taus: list[float] = []
    stalls: list[float] = []
    for direction in (1.0, -1.0):
        _stop(rec)
        rough = _ramp(rec, direction, 0.0, fast_ramp_v_per_s, v_max, dt_s)
        _stop(rec)
        breakaway[direction] = _ramp(rec, direction, 0.9 * rough, slow_ramp_v_per_s, v_max, dt_s)
        speeds = []
        for j, lv in enumerate(levels_v):
            i0 = len(rec.theta) - 1
            rec.hold(direction * lv, n_hold)
            th = np.asarray(rec.theta[i0:]) * direction
            w = (th[-1] - th[-1 - n_win]) / (n_win * dt_s)
            if th[-1] == th[-1 - n_win]:
                break  # stalled: the Stribeck dip is below this level
            speeds.append(w)
            pts.append((lv, w))
            if j == 1 and levels_v[0] >= linear_above_v and lv >= linear_above_v:
                gain = th[-1] - th[0] - w * n_hold * dt_s
                dw = speeds[0] - w
                tau = 0.02
                for _ in range(20):
                    tau = gain / (dw * (1.0 - math.exp(-hold_s / tau)))
                taus.append(tau)
        else:
            stalls.append((_stall_voltage(rec, direction, levels_v[-1], stall_ramp_v_per_s, dt_s), speeds[-1]))
        _stop(rec)
    lin = np.array([(v, w) for v, w in pts if v >= linear_above_v])
    if len(lin) < 2:
        raise RuntimeError("need at least two staircase levels in the linear range")
    # w = K V - K f_k
    slope, icpt = np.polyfit(lin[:, 0], lin[:, 1], 1)
    k = float(slope)
    f_k = float(-icpt / slope)
    f_s = 0.5 * (breakaway[1.0] + breakaway[-1.0])
    tau = float(np.mean(taus))
    ws = [w for w in (stribeck_velocity_from_stall(v, k, tau, f_k, f_s, levels_v[-1], w0, stall_ramp_v_per_s, dt_s)
                      for v, w0 in stalls) if w is not None]
    w_s = float(np.mean(ws)) if ws else FrictionEstimate().stribeck_velocity_head_rad_s
    fr = FrictionEstimate(breakaway_v=f_s, kinetic_v=max(f_k, 0.0), stribeck_velocity_head_rad_s=w_s)
    return DriveIdentification(
        k_head_rad_s_per_v=k, tau_s=tau, friction=fr,
        breakaway_pos_v=breakaway[1.0], breakaway_neg_v=breakaway[-1.0],
        stall_v=tuple(v for v, _ in stalls), duration_s=len(rec.u) * dt_s,
        levels=tuple((float(v), float(w)) for v, w in pts))
