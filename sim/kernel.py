"""Compiled integration kernel of the drive with its effects (numba, no I/O, time passed in).

Integration scheme (one 2 ms control period = ``n_sub`` substeps of h):

* The linear electromechanical part (current, motor angle, motor speed) is advanced by its
  **exact ZOH transition** over h (matrices from sim/linear.py), so the electrical pole
  L/R ~ 13 us, 150x faster than h, is integrated exactly and cannot destabilize it
  (forward Euler at 2 ms diverges). With every effect off the result equals
  python-control's ``c2d`` model to rounding.
* Nonlinear torques (friction, cogging, back-EMF ripple) are held over a substep.
  Dry friction is **implicit**: the friction torque is chosen in the admissible set
  [-F_hold, F_hold] so that the speed would reach exactly zero if it can (Moreau-type
  time stepping). This gives true sticking: no motion from standstill until the drive
  torque beats the static level, and no chattering about zero speed.
* Backlash splits the train into a motor side and a head side; across the gap the head
  coasts with its bearing damping, in contact both move as one (momentum-conserving
  inelastic impact on closing, separation when the contact torque would pull).

State vector x: [i_a, theta_m, omega_m, theta_l, omega_l, contact_side, step_index]
(motor-shaft angles; theta_l is the head angle times N).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# --- configuration vector layout -------------------------------------------------------
C_R, C_L, C_KT, C_KE, C_J, C_B, C_N, C_NSUB, C_DT = range(9)
C_FRIC_COULOMB, C_FRIC_STR_K, C_FRIC_STR_S, C_FRIC_STR_WS, C_FRIC_MV = range(9, 14)
C_DEADZONE, C_SAT, C_DELAY_S = range(14, 17)
C_ENC_COUNTS, C_ENC_AT_HEAD = range(17, 19)
C_COG_AMP, C_COG_PER, C_COG_PHASE = range(19, 22)
C_CUR_OFFSET, C_CUR_NOISE, C_RIPPLE, C_RIPPLE_SEG = range(22, 26)
C_BACKLASH, C_JL_FRAC, C_BL_BFRAC = range(26, 29)
N_CFG = 29

# --- state vector layout ----------------------------------------------------------------
X_I, X_TM, X_WM, X_TL, X_WL, X_SIDE, X_K = range(7)
N_STATE = 7

# --- output columns per control sample ----------------------------------------------------
O_THETA_MEAS, O_CURRENT_MEAS, O_THETA_HEAD, O_OMEGA_HEAD, O_CURRENT, O_THETA_MOTOR, O_V_TERMINAL = range(7)
N_OUT = 7

HIST_LEN = 4096  # command history ring (delays up to HIST_LEN - 2 control periods)


@njit(cache=True, error_model="numpy")
def shape_command(u, cfg):
    """Supply saturation, then driver dead zone (order of the H-bridge electronics)."""
    sat = cfg[C_SAT]
    if u > sat:
        u = sat
    elif u < -sat:
        u = -sat
    dz = cfg[C_DEADZONE]
    if dz > 0.0:
        if abs(u) <= dz:
            u = 0.0
        elif u > 0.0:
            u = u - dz
        else:
            u = u + dz
    return u


@njit(cache=True, error_model="numpy")
def measure_theta(x, cfg):
    """Encoder reading of the head angle (rad): floor-quantized at the shaft the encoder sits on."""
    n_gear = cfg[C_N]
    counts = cfg[C_ENC_COUNTS]
    at_head = cfg[C_ENC_AT_HEAD] > 0.0
    th = x[X_TL] / n_gear if at_head else x[X_TM]
    if counts > 0.0:
        q = 2.0 * math.pi / counts
        th = math.floor(th / q) * q
    return th if at_head else th / n_gear


@njit(cache=True, error_model="numpy", inline="always")
def friction_level(w, fric):
    """Friction magnitude at speed w (eq 4.16 plus Coulomb); fric = [f_c, f_k, f_max, w_s, m_v].

    At w = 0 this is the static (breakaway) level f_c + f_max."""
    r = w / fric[3]
    return fric[0] + fric[1] + (fric[2] - fric[1]) * math.exp(-r * r) + fric[4] * abs(w)



@njit(cache=True, error_model="numpy", inline="always")
def _linear_step(m, i0, th0, w0, v, t):
    """Exact ZOH transition of [i, theta, omega] with inputs [V, T]; m = [Phi | Gamma] (3x5)."""
    i1 = m[0, 0] * i0 + m[0, 1] * th0 + m[0, 2] * w0 + m[0, 3] * v + m[0, 4] * t
    th1 = m[1, 0] * i0 + m[1, 1] * th0 + m[1, 2] * w0 + m[1, 3] * v + m[1, 4] * t
    w1 = m[2, 0] * i0 + m[2, 1] * th0 + m[2, 2] * w0 + m[2, 3] * v + m[2, 4] * t
    return i1, th1, w1


@njit(cache=True, error_model="numpy", inline="always")
def _body_step(m, i0, th0, w0, v, t_ext, fric, has_friction):
    """One substep of a body with implicit dry friction. Returns i, theta, omega, friction torque."""
    i1, th1, w1 = _linear_step(m, i0, th0, w0, v, t_ext)
    if not has_friction:
        return i1, th1, w1, 0.0
    g = m[2, 4]  # speed change per unit torque held over the substep
    f_needed = w1 / g
    static = fric[0] + fric[2]
    kinetic = friction_level(w0, fric) if w0 != 0.0 else static
    hold = max(static, kinetic)
    if w0 == 0.0 or (w1 > 0.0) != (w0 > 0.0) or abs(f_needed) <= kinetic:
        if abs(f_needed) <= hold:
            # sticks (or comes to rest within the substep)
            i2 = i1 - m[0, 4] * f_needed
            if w0 == 0.0:
                th2 = th0
            else:
                th2 = th1 - m[1, 4] * f_needed
            return i2, th2, 0.0, f_needed
        f = static if w1 > 0.0 else -static
    else:
        f = kinetic if w0 > 0.0 else -kinetic
    return i1 - m[0, 4] * f, th1 - m[1, 4] * f, w1 - g * f, f


@njit(cache=True, error_model="numpy")
def advance(x, hist, cfg, mats, u_cmd, noise, out):
    """Advance len(u_cmd) control periods. out[k] holds the sensors sampled at the start of
    period k (before u_cmd[k] is applied), as the firmware samples then computes.

    mats[0]: lumped train [Phi|Gamma] over one substep; mats[1]: motor side alone (backlash).
    noise[k]: standard normal draw for the current sensor at sample k.
    """
    n_sub = int(cfg[C_NSUB])
    dt = cfg[C_DT]
    h = dt / n_sub
    n_gear = cfg[C_N]
    ke = cfg[C_KE]
    delay_sub = int(round(cfg[C_DELAY_S] / h))
    has_friction = (cfg[C_FRIC_COULOMB] + cfg[C_FRIC_STR_K] + cfg[C_FRIC_STR_S]) > 0.0
    gap = cfg[C_BACKLASH] * 0.5
    j_total = cfg[C_J]
    j_l = j_total * cfg[C_JL_FRAC]
    j_m = j_total - j_l
    b_l = cfg[C_B] * cfg[C_BL_BFRAC]
    decay_l = math.exp(-h * b_l / j_l) if j_l > 0.0 else 1.0
    ripple = cfg[C_RIPPLE]
    cog = cfg[C_COG_AMP]
    fric = np.empty(5)
    fric[0] = cfg[C_FRIC_COULOMB]
    fric[1] = cfg[C_FRIC_STR_K]
    fric[2] = cfg[C_FRIC_STR_S]
    fric[3] = cfg[C_FRIC_STR_WS]
    fric[4] = cfg[C_FRIC_MV]
    m_lumped = mats[0]
    m_motor = mats[1]
    n_steps = u_cmd.shape[0]
    for k in range(n_steps):
        kg = int(x[X_K])
        # ---- sample the sensors at t_k
        theta_meas = measure_theta(x, cfg)
        out[k, O_THETA_MEAS] = theta_meas
        out[k, O_CURRENT_MEAS] = x[X_I] + cfg[C_CUR_OFFSET] + cfg[C_CUR_NOISE] * noise[k]
        out[k, O_THETA_HEAD] = x[X_TL] / n_gear
        out[k, O_OMEGA_HEAD] = x[X_WL] / n_gear
        out[k, O_CURRENT] = x[X_I]
        out[k, O_THETA_MOTOR] = x[X_TM]
        # ---- the command enters the history (shaped by the electronics)
        hist[kg % HIST_LEN] = shape_command(u_cmd[k], cfg)
        v_sum = 0.0
        for j in range(n_sub):
            gs = kg * n_sub + j - delay_sub
            v = hist[(gs // n_sub) % HIST_LEN] if gs >= 0 else 0.0
            v_sum += v
            i0 = x[X_I]
            tm = x[X_TM]
            wm = x[X_WM]
            t_ext = 0.0
            if cog != 0.0:
                t_ext += cog * math.sin(cfg[C_COG_PER] * tm + cfg[C_COG_PHASE])
            v_eff = v
            if ripple != 0.0:
                v_eff -= ke * wm * ripple * math.sin(cfg[C_RIPPLE_SEG] * tm)
            if gap <= 0.0:
                i1, tm1, wm1, _f = _body_step(m_lumped, i0, tm, wm, v_eff, t_ext, fric, has_friction)
                x[X_I] = i1
                x[X_TM] = tm1
                x[X_WM] = wm1
                x[X_TL] = tm1
                x[X_WL] = wm1
                continue
            # ---- backlash: contact or free
            side = x[X_SIDE]
            tl = x[X_TL]
            wl = x[X_WL]
            if side != 0.0:
                i1, tm1, wm1, _f = _body_step(m_lumped, i0, tm, wm, v_eff, t_ext, fric, has_friction)
                # torque the contact must pass to the head to follow the motor side
                t_contact = j_l * (wm1 - wm) / h + b_l * wm
                if t_contact * side >= 0.0:
                    x[X_I] = i1
                    x[X_TM] = tm1
                    x[X_WM] = wm1
                    x[X_TL] = tm1 - side * gap
                    x[X_WL] = wm1
                    continue
                side = 0.0
            # free flight across the gap
            i1, tm1, wm1, _f = _body_step(m_motor, i0, tm, wm, v_eff, t_ext, fric, has_friction)
            wl1 = wl * decay_l
            if b_l > 0.0:
                tl1 = tl + wl * (1.0 - decay_l) * j_l / b_l
            else:
                tl1 = tl + wl * h
            rel = tm1 - tl1
            if rel >= gap or rel <= -gap:
                side = 1.0 if rel >= gap else -1.0
                w_common = (j_m * wm1 + j_l * wl1) / j_total
                wm1 = w_common
                wl1 = w_common
                tl1 = tm1 - side * gap
            x[X_I] = i1
            x[X_TM] = tm1
            x[X_WM] = wm1
            x[X_TL] = tl1
            x[X_WL] = wl1
            x[X_SIDE] = side
        out[k, O_V_TERMINAL] = v_sum / n_sub
        x[X_K] = kg + 1


@njit(cache=True, error_model="numpy")
def run_pi_position(x, hist, cfg, mats, theta_ref, kp, ki, u_max, noise, out, u_log):
    """A 500 Hz PI position loop on the measured head angle around the plant (benchmark
    workload). Integrator clamped so that ki * integral stays within +-u_max (anti-windup)."""
    dt = cfg[C_DT]
    integ = 0.0
    u = np.zeros(1)
    row = np.zeros((1, N_OUT))
    nz = np.zeros(1)
    for k in range(theta_ref.shape[0]):
        nz[0] = noise[k]
        th = measure_theta(x, cfg)
        e = theta_ref[k] - th
        integ += e * dt
        lim = u_max / ki if ki > 0.0 else 0.0
        if integ > lim:
            integ = lim
        elif integ < -lim:
            integ = -lim
        uk = kp * e + ki * integ
        if uk > u_max:
            uk = u_max
        elif uk < -u_max:
            uk = -u_max
        u[0] = uk
        u_log[k] = uk
        advance(x, hist, cfg, mats, u, nz, row)
        for c in range(N_OUT):
            out[k, c] = row[0, c]
