"""``best``: our controller — a proximate time-optimal servo (PTOS) on the nominal model with a
model-based speed observer, model and friction feed-forward, and a stiction-aware final approach.

Why this structure (docs/controllers.md, "Our design"): the minimum-time move of this drive is
bang-bang (sim/control/bound.py): full voltage until the head meets the *braking curve* — the
set of (distance, speed) from which full reverse voltage stops it exactly at the target — then
full reverse. A time-indexed trajectory fixes that switching instant from the nominal model; a
plant 20 % slower then lags its plan and overshoots. PTOS (Workman 1987; Franklin, Powell &
Workman, *Digital Control*, §14.2) closes the loop *around the braking curve* instead: the speed
command is the curve evaluated at the measured remaining distance, so each plant brakes where it
must. Margin: the curve is computed for a braking voltage of ``brake_fraction`` x supply, leaving
headroom for parameter spread and friction; near the target the curve is replaced by a linear
zone (speed = k_lin x distance) whose slope matches it, so the approach is smooth.

Model: with ``model=`` (a ``DriveIdentification`` from the start-up experiment,
sim/control/identify.py) the identified K, tau, friction and per-direction breakaway, and a braking
curve that counts the friction as braking too (``StoppingCurves``); without it the nominal model
(sim/params.py) and the thesis's friction observations (sim/control/friction.py). Never simulator
truth. Pieces:

* observer: the reduced model omega' = (K u_eff - omega)/tau, theta' = omega, with u_eff the
  command minus the estimated friction voltage, corrected by the encoder (read at the middle of
  its count, +q/2), current-estimator form with poles at ``observer_pole``;
* speed command: omega_cmd = sgn(e) w(|e|), w the braking curve / linear zone (above);
* voltage: u = (omega_cmd + tau d/dt omega_cmd)/K  (model inverse, eq 3.9)
  + friction feed-forward (eq 4.16-4.20, Stribeck, at the estimated speed)
  + k_v (omega_cmd - omega_hat), saturated at the supply;
* stiction: at rest outside the dead band the command ramps from ``ramp_start`` x breakaway
  upwards until the encoder moves (breakaway found by the plant itself, so a plant whose
  stiction differs from the estimate still starts), then the moving law takes over;
* dead band: inside +-``deadband_rad`` and at rest the output is 0 and static friction holds
  the head (no hunting; the thesis's steady-state error goal is met inside the band).

Landing law (issue 13, the default with an identified ``model``): a move that starts at least
``landing_min_rad`` (2 mrad) from the target replaces the continuous PTOS law above by its
discrete-time form: each period the voltage is the one that, held over the period (exact ZOH of
the reduced model, friction at the present speed), puts the predicted (distance, speed) on the
braking curve, capped near the target by the line w = ``landing_k_lin_per_s`` x d (500 s^-1: one
period per e-fold, the most the 2 ms sampling carries without chatter). The continuous law's linear
zone (250 s^-1 up to ~8.7 mrad, where that line meets the curve) spent ~20 ms creeping over the
last mrad; the landing law brakes on the curve to the target (0.1 rad: 56 ms against 68 ms, bound
38 ms). Moves shorter than 2 mrad keep the PTOS law with ``k_lin_per_s`` = 400 s^-1 (250 for the
nominal firmware twin): there the breakaway dominates, and the landing law, which counts the full
breakaway friction right after the head breaks free, overshoots. The law is chosen when a move
starts from rest; a stall near the target finishes with the PTOS law.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import place_poles

from sim.control.base import DT_S, ControlInput, clamp, shortest_path_error_rad, sign
from sim.control.friction import THESIS_FRICTION, FrictionEstimate
from sim.control.identify import DriveIdentification
from sim.params import NOMINAL, DriveParams, dc_gain_head_rad_s_per_v, mechanical_time_constant_s


def braking_distance_rad(w_rad_s: float, c_rad_s: float, tau_s: float) -> float:
    """Distance to stop from speed w with constant reverse voltage: tau (w - c ln(1 + w/c)),
    c = K U_brake (the first-order model of eq 3.9)."""
    return tau_s * (w_rad_s - c_rad_s * math.log1p(w_rad_s / c_rad_s))


def braking_speed_rad_s(d_rad: float, c_rad_s: float, tau_s: float) -> float:
    """Inverse of ``braking_distance_rad`` (Newton, started from the small-distance sqrt law)."""
    if d_rad <= 0.0:
        return 0.0
    w = math.sqrt(2.0 * c_rad_s * d_rad / tau_s)
    w = min(w, d_rad / tau_s + c_rad_s)  # large-distance asymptote d ~ tau w
    for _ in range(30):
        f = braking_distance_rad(w, c_rad_s, tau_s) - d_rad
        df = tau_s * w / (c_rad_s + w)
        step = f / df
        w = max(w - step, 0.5 * w)
        if abs(step) < 1e-12 * (1.0 + w):
            break
    return w


class StoppingCurves:
    """Distance to stop D(w) under a constant voltage -U_b against the motion *with* the friction
    of eq 4.16 (which brakes too, most strongly near standstill), on the reduced model:
    w' = -(K (U_b + F(w)) + w)/tau, so D(w) = int_0^w tau v / (K (U_b + F(v)) + v) dv. Tabulated
    (trapezoid on a grid dense near 0) and inverted by interpolation; U_b = 0 is the coasting curve."""

    def __init__(self, k: float, tau: float, friction: FrictionEstimate, u_brake_v: float, w_max: float,
                 n: int = 1500):
        x = np.linspace(0.0, 1.0, n)
        self.w = w_max * x * x
        decel = np.array([k * (u_brake_v + friction.level_v(v)) + v for v in self.w])
        integrand = tau * self.w / decel
        self.d = np.concatenate([[0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(self.w))])
        self.k, self.tau, self.u_b, self.friction = k, tau, u_brake_v, friction

    def distance(self, w: float) -> float:
        return float(np.interp(w, self.w, self.d))

    def speed(self, d: float) -> float:
        return float(np.interp(d, self.d, self.w))

    def slope(self, w: float) -> float:
        """dw/dD on the curve: (K (U_b + F(w)) + w) / (tau w)."""
        return (self.k * (self.u_b + self.friction.level_v(w)) + w) / (self.tau * max(w, 1e-6))


NOMINAL_K_LIN_PER_S = 250.0
IDENTIFIED_K_LIN_PER_S = 400.0


class BestController:
    def __init__(self, name: str = "best", drive: DriveParams = NOMINAL,
                 friction: FrictionEstimate = THESIS_FRICTION, brake_fraction: float = 0.75,
                 k_lin_per_s: float | None = None, k_v_v_per_rad_s: float = 3.0,
                 observer_poles: tuple[float, float, float] = (0.4, 0.45, 0.7),
                 deadband_rad: float = 12e-6, ramp_start: float = 0.85, ramp_v_per_s: float = 50.0,
                 coast_friction_fraction: float = 0.8, fine_zone_rad: float = 5e-4,
                 ff_fraction: float = 1.0, learn_breakaway: bool = False, k_iv_v_per_rad: float = 0.0,
                 v_int_max_v: float = 1.0, landing: bool | None = None, landing_k_lin_per_s: float = 500.0,
                 landing_min_rad: float = 2e-3,
                 model: DriveIdentification | None = None, friction_brake_curve: bool | None = None,
                 encoder_quantum_rad: float | None = None, dt_s: float = DT_S):
        self.name = name
        self.dt_s = dt_s
        # the deployed tuning (an identified plant) differs from the firmware twin's (nominal model)
        identified = model is not None
        if k_lin_per_s is None:
            k_lin_per_s = IDENTIFIED_K_LIN_PER_S if identified else NOMINAL_K_LIN_PER_S
        if landing is None:
            landing = identified
        self.v_max = drive.supply_voltage_v
        if model is not None:
            # identified at start-up (sim/control/identify.py): K, tau and friction of this plant
            self.k, self.tau, friction = model.k_head_rad_s_per_v, model.tau_s, model.friction
        else:
            self.k = dc_gain_head_rad_s_per_v(drive)
            self.tau = mechanical_time_constant_s(drive)
        self.model = model
        self.friction = friction
        self.c_brake = self.k * brake_fraction * drive.supply_voltage_v
        self.k_lin = k_lin_per_s
        # linear zone up to where its line meets the braking curve
        lo, hi = 1e-9, 10.0
        for _ in range(80):
            mid = math.sqrt(lo * hi)
            if braking_speed_rad_s(mid, self.c_brake, self.tau) > k_lin_per_s * mid:
                lo = mid
            else:
                hi = mid
        self.d_lin = hi
        self.k_v = k_v_v_per_rad_s
        if encoder_quantum_rad is None:
            from sim.rig import ENCODER_COUNTS_PER_MOTOR_REV

            encoder_quantum_rad = 2.0 * math.pi / (ENCODER_COUNTS_PER_MOTOR_REV * drive.gear_ratio)
        self.q = encoder_quantum_rad
        self.deadband = deadband_rad
        self.ramp_start = ramp_start
        self.ramp_rate = ramp_v_per_s
        # coasting (u = 0) is braked by friction: the same braking law with c = K F_coast
        self.c_coast = self.k * coast_friction_fraction * friction.breakaway_v
        self.fine_zone = fine_zone_rad
        # braking curve that counts the friction as braking too (default when the plant was identified)
        self.brake_curve = None
        if (model is not None) if friction_brake_curve is None else friction_brake_curve:
            self.brake_curve = StoppingCurves(self.k, self.tau, friction, brake_fraction * drive.supply_voltage_v,
                                              1.5 * self.k * drive.supply_voltage_v)
            lo, hi = 1e-9, 10.0
            for _ in range(80):
                mid = math.sqrt(lo * hi)
                if self.brake_curve.speed(mid) > k_lin_per_s * mid:
                    lo = mid
                else:
                    hi = mid
            self.d_lin = hi
        self.ff_fraction = ff_fraction
        self.landing = landing
        self.landing_k_lin = landing_k_lin_per_s
        self.landing_min = landing_min_rad
        self.learn = learn_breakaway
        self.k_iv = k_iv_v_per_rad
        self.v_int_max = v_int_max_v
        # observer on the reduced model, exact ZOH; current-estimator gains by pole placement
        a_w = math.exp(-dt_s / self.tau)
        self._a_w = a_w
        self._b_w = self.k * (1.0 - a_w)
        self._c_th = self.tau * (1.0 - a_w)
        self._d_th = self.k * (dt_s - self.tau * (1.0 - a_w))
        # 3-state observer [theta, omega, d]: d is the voltage the friction model misses (learned
        # online, so a plant whose friction differs from the estimate does not bias omega_hat).
        # Current-estimator gains: eigenvalues of (I - L C) Phi placed at observer_poles.
        phi = np.array([[1.0, self._c_th, self._d_th], [0.0, a_w, self._b_w], [0.0, 0.0, 1.0]])
        c_row = np.array([[1.0, 0.0, 0.0]])
        # scipy's pole placement (what python-control's ``place`` calls): building a controller
        # does not load python-control (~1 s of every simulator start)
        gain = place_poles(phi.T, (c_row @ phi).T, list(observer_poles)).gain_matrix
        self.l1, self.l2, self.l3 = (float(v) for v in np.asarray(gain).ravel())
        self.reset(0.0)

    def reset(self, theta_rad: float) -> None:
        self.theta_hat = theta_rad + 0.5 * self.q
        self.omega_hat = 0.0
        self.d_hat = 0.0
        self.u_prev = 0.0
        self.theta_meas_prev = theta_rad
        self.ramp_v = 0.0
        self.stuck = True
        self.still_samples = 0
        self.v_int = 0.0
        self.fscale = 1.0
        self.move_landing = False

    def _observe(self, theta_meas: float) -> None:
        # predict with the command applied over the last period, minus estimated friction
        if abs(self.omega_hat) > 1e-3:
            u_eff = self.u_prev - self.friction.level_v(self.omega_hat) * sign(self.omega_hat)
        else:
            u_eff = self.u_prev - clamp(self.u_prev, self.friction.breakaway_v)
        u_eff += self.d_hat
        th = self.theta_hat + self._c_th * self.omega_hat + self._d_th * u_eff
        w = self._a_w * self.omega_hat + self._b_w * u_eff
        nu = shortest_path_error_rad(theta_meas + 0.5 * self.q, th)
        self.theta_hat = th + self.l1 * nu
        self.omega_hat = w + self.l2 * nu
        self.d_hat = clamp(self.d_hat + self.l3 * nu, self.friction.breakaway_v)
        moved = theta_meas != self.theta_meas_prev
        self.theta_meas_prev = theta_meas
        self.still_samples = 0 if moved else self.still_samples + 1
        if moved:
            if self.stuck and self.ramp_v > 0.0 and self.learn:
                # breakaway found by the ramp: rescale the friction estimate (coast, feed-forward)
                seen = max(self.ramp_v - 0.5 * self.ramp_rate * self.dt_s, 0.3 * self.friction.breakaway_v)
                self.fscale = seen / self.friction.breakaway_v
            self.stuck = False
        elif self.still_samples >= 2:  # < 1 count in 2 samples: slower than 1.3 mrad/s
            self.stuck = True

    def _curve_speed(self, d: float) -> float:
        """Signed speed of the braking curve at signed distance d (towards the target > 0)."""
        a = abs(d)
        if self.brake_curve is not None:
            w = self.brake_curve.speed(a)
        else:
            w = braking_speed_rad_s(a, self.c_brake, self.tau)
        w = min(w, self.landing_k_lin * a)
        return w if d >= 0.0 else -w

    def _landing_voltage(self, d: float, s: float) -> float:
        """Discrete-time approach to the braking curve: the voltage that, held over the next period
        (exact ZOH of the reduced model, friction at the present speed), puts the predicted state
        (distance d', speed v') on the curve, v' = W(d'). The prediction is monotone in the input, so
        bisection finds it; beyond the supply it saturates (full acceleration far from the curve).
        This replaces the continuous PTOS law and its linear zone, whose exponential approach spent
        ~20 ms on the last few mrad; on the curve the head brakes at U_b + friction to a stop at d = 0."""
        v = s * self.omega_hat
        lo, hi = -2.0 * self.v_max, 2.0 * self.v_max
        for _ in range(32):
            p = 0.5 * (lo + hi)
            d1 = d - self._c_th * v - self._d_th * p
            v1 = self._a_w * v + self._b_w * p
            if v1 > self._curve_speed(d1):
                hi = p
            else:
                lo = p
        w_f = self.omega_hat if abs(self.omega_hat) > 1e-3 else s * 1e-3
        f = self.fscale * self.friction.level_v(w_f) * sign(w_f)
        return s * 0.5 * (lo + hi) + f - self.d_hat

    def update(self, inp: ControlInput) -> float:
        self._observe(inp.theta_rad)
        if self.stuck:
            self.omega_hat = 0.0
            self.d_hat = 0.0
            self.theta_hat = inp.theta_rad + 0.5 * self.q
        e = shortest_path_error_rad(inp.theta_ref_rad, self.theta_hat)
        d, s = abs(e), sign(e)
        if d <= self.deadband and (self.stuck or abs(self.omega_hat) < 0.01):
            self.ramp_v = 0.0
            self.u_prev = 0.0
            return 0.0
        if d < self.d_lin:
            w_cmd, slope = self.k_lin * d, self.k_lin
        elif self.brake_curve is not None:
            w_cmd = self.brake_curve.speed(d)
            slope = self.brake_curve.slope(w_cmd)
        else:
            w_cmd = braking_speed_rad_s(d, self.c_brake, self.tau)
            slope = (self.c_brake + w_cmd) / (self.tau * w_cmd)
        omega_cmd = s * w_cmd
        u_model = (omega_cmd - self.tau * slope * self.omega_hat) / self.k
        if self.stuck:
            # a move starts from rest: the landing law for long moves, the PTOS law for short ones
            self.move_landing = self.landing and d >= self.landing_min
        if self.stuck:
            # breakaway search: ramp from below the estimated breakaway until the encoder moves
            if self.ramp_v == 0.0:
                held = abs(self.u_prev) if self.u_prev * s > 0.0 else 0.0
                brk = self.model.breakaway_v(s) if self.model is not None else self.friction.breakaway_v
                self.ramp_v = max(self.ramp_start * self.fscale * brk, held)
            else:
                self.ramp_v += self.ramp_rate * self.dt_s
            u = s * self.ramp_v + u_model + self.k_v * omega_cmd
            self.v_int = 0.0
        elif not self.move_landing and d < self.fine_zone and s * self.omega_hat > 0.0 and (
                braking_distance_rad(abs(self.omega_hat), self.c_coast * self.fscale, self.tau) >= d):
            # final approach: friction alone stops the head within the remaining distance
            self.ramp_v = 0.0
            u = 0.0
        elif self.move_landing:
            self.ramp_v = 0.0
            u = self._landing_voltage(d, s)
        else:
            self.ramp_v = 0.0
            w_f = self.omega_hat if abs(self.omega_hat) > 1e-3 else omega_cmd
            u_fric = self.fscale * self.friction.level_v(w_f) * sign(w_f)
            w_err = omega_cmd - self.omega_hat
            # integral of the speed error learns the friction mismatch while moving
            self.v_int = clamp(self.v_int + self.k_iv * w_err * self.dt_s, self.v_int_max)
            u = u_model + self.ff_fraction * u_fric - self.d_hat + self.k_v * w_err + self.v_int
        u = clamp(u, self.v_max)
        self.u_prev = u
        return u
