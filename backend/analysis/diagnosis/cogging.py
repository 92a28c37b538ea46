"""Cogging read off the torque balance: a start point (period count, phase, amplitude) for the fit.

Cogging is a torque periodic in the motor angle, T(theta_m) = A sin(p theta_m + phase) (sim/effects.py
``CoggingTorque``; it adds to the motor torque in the kernel's J dw/dt = K_T i - b w + T). Fitted
through the short-horizon predictor alone, its period is hard to pin: a prediction over 50 samples
at speed w keeps the cogging's phase only if the predicted angle does, so the prediction error is
rough in (p, phase), and a few seconds of fit blocks with little crawl let a wrong period count
reduce the fit-block error as much as the true one (issue 12, run D: 540/9 p = 8 fitted for 13).

The torque balance is local in time and needs no prediction: at each sample the motor torque the
drive model leaves unexplained,

    y = J dw/dt + b w - K_T i,

is the cogging torque plus the drive's own errors. Per period count p, a weighted linear least
squares of y on [dw/dt, w, sgn(w), 1] (a wrong inertia, viscous or Coulomb friction, a current
offset) and [sin(p theta_m), cos(p theta_m)] gives the amplitude and the phase, and its share of
the weighted residual it removes ranks the period counts (an angle-domain periodogram). Weights:
moving samples only (at standstill the torque can be anything inside the static band) and, per p,
1 / (1 + (p w / w_c)^2): the cogging ripple at p w rad/s must lie inside the pass band of the
derivative filter (a cubic Savitzky-Golay over 9 samples, w_c = 2 pi 0.03 / dt, 15 Hz at 500 Hz),
where inertia does not filter it away from the measured acceleration.

Only the fit blocks are read (the caller passes their segments), and the result is a start point
(``grid_seeds``, the seeds of the cogging fit in motor_fit.EffectFitter):
the fit through the predictor and the significance test on the choice blocks decide, unchanged.
Not used when the angle reading cannot resolve the period (an encoder step of more than a quarter
of a cogging period at the motor), without a current signal, or beside a gear play (the head
angle does not tell where the motor is inside the play, which it crosses at every slow reversal).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter

from .motor_data import SPEED_WINDOW
from .quant import reading_step

WINDOW = 9
ORDER = 3
CUTOFF_SHARE = 0.03  # w_c = 2 pi CUTOFF_SHARE / dt
MAX_PERIODS = 16
MIN_WEIGHT = 2.0  # weight (slow-sample equivalents) below which a period count is not read


def fit_ranges(starts: np.ndarray, horizon: int, warmup: int, lo: int = 0) -> list[tuple[int, int]]:
    """Contiguous sample ranges covered by the prediction segments (warm-up included)."""
    out: list[list[int]] = []
    for k0 in np.sort(starts):
        a, b = max(int(k0) - warmup, lo), int(k0) + horizon + 1
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def crawl_speed_rad_s(dt_s: float, periods: int = 6) -> float:
    """Motor speed below which a cogging of ``periods`` per turn ripples inside the pass band."""
    return 2 * np.pi * CUTOFF_SHARE / dt_s / periods


def speed_noise_rad_s(theta_motor: np.ndarray, dt_s: float) -> float:
    """Standard deviation of the derivative filter's speed at standstill, from the angle's own
    noise: the smoothing residual r = theta - SG(theta) has variance sigma^2 (1 - c_0) for white
    noise (c_0 the filter's centre weight), and the derivative filter's gain is sqrt(sum d_k^2) / dt.
    An encoder's rounding counts as about its q^2 / 12 where the angle moves."""
    smooth = savgol_coeffs(WINDOW, ORDER)
    resid = theta_motor - savgol_filter(theta_motor, WINDOW, ORDER)
    # robust (1.4826 x the median absolute residual): a step in speed or a reversal leaves a few
    # large residuals that a plain standard deviation would count as noise
    sigma = 1.4826 * float(np.median(np.abs(resid))) / np.sqrt(max(1.0 - float(smooth[WINDOW // 2]), 1e-3))
    return sigma * float(np.sqrt(np.sum(savgol_coeffs(WINDOW, ORDER, deriv=1) ** 2))) / dt_s


def motor_speed(theta_head: np.ndarray, gear_ratio: float, dt_s: float) -> tuple[np.ndarray, float]:
    """(motor speed from the head angle by the Savitzky-Golay derivative, rad/s; its noise at
    standstill, ``speed_noise_rad_s``). ``theta_head`` longer than ``WINDOW``."""
    th = theta_head * gear_ratio
    return savgol_filter(th, WINDOW, ORDER, deriv=1, delta=dt_s), speed_noise_rad_s(th, dt_s)


def slow_share(theta_head: np.ndarray, gear_ratio: float, dt_s: float, periods: int = 6) -> float:
    """Share of the samples that move (speed beyond 3 x its noise at standstill,
    ``speed_noise_rad_s``) slowly enough that a cogging of ``periods`` per motor turn is not
    averaged out: p |w_m| < w_c (the excitation advisor's measure). Until the fifth session
    "moving" was 1 % of the 99th percentile of the speed (~14 rad/s on the benchmark's logs), so
    only 14-16 rad/s counted as a crawl."""
    if len(theta_head) <= WINDOW:
        return 0.0
    w, noise = motor_speed(theta_head, gear_ratio, dt_s)
    moving = np.abs(w) > max(3.0 * noise, 1e-9 * float(np.max(np.abs(w))))
    return float(np.mean(moving & (np.abs(w) < crawl_speed_rad_s(dt_s, periods))))


def torque_rows(data, drive, ranges: list[tuple[int, int]], runs: list[tuple[int, int]] | None = None,
                cluster_s: float = 0.05):
    """(theta_m, w_m, dw_m/dt, i, y, cluster) over the samples of ``ranges``, each cut at run
    boundaries (the Savitzky-Golay filters never cross one; their extrapolated edge samples are
    left out): y = J dw/dt + b w - K_T i is the motor torque the drive model leaves unexplained
    (J dw/dt = K_T i - b w + T_ext, so y = T_ext: cogging minus friction). ``cluster`` numbers
    consecutive stretches of ``cluster_s`` (for errors robust to the residual's correlation in
    time). None when no range holds enough samples."""
    n = drive.gear_ratio
    run_list = runs or [(0, len(data.theta_rad))]
    per = max(int(round(cluster_s / data.dt_s)), 1)
    cols, cid, c0 = [], [], 0
    for a, b in ranges:
        for ra, rb in run_list:
            x, y = max(a, ra), min(b, rb)
            if y - x < 2 * WINDOW:
                continue
            th = data.theta_rad[x:y] * n
            w = savgol_filter(th, WINDOW, ORDER, deriv=1, delta=data.dt_s)
            acc = savgol_filter(th, WINDOW, ORDER, deriv=2, delta=data.dt_s)
            h = WINDOW // 2  # the filters' edge samples are extrapolated: left out
            cols.append(np.column_stack([th, w, acc, data.current_a[x:y]])[h:-h])
            cid.append(c0 + np.arange(len(cols[-1])) // per)
            c0 = int(cid[-1][-1]) + 1
    if not cols:
        return None
    th, w, acc, i = np.concatenate(cols).T
    y = drive.inertia_kg_m2 * acc + drive.viscous_damping_nm_s_per_rad * w - drive.torque_constant_nm_per_a * i
    return th, w, acc, i, y, np.concatenate(cid)


def moving_samples(w: np.ndarray) -> np.ndarray:
    """Samples that move (beyond 1 % of the 99th percentile of |w|): at standstill the torque can be
    anything inside the static band."""
    return np.abs(w) > 0.01 * max(float(np.percentile(np.abs(w), 99)), 1e-12)


# Huber's tuning constant (95 % efficiency under Gaussian errors): residuals beyond HUBER_K robust
# standard deviations weigh HUBER_K sigma / |r| (issue 12, fifteenth session; the textbook value, not tuned)
HUBER_K = 1.345
HUBER_ITERATIONS = 3


def huber_weights(x: np.ndarray, y: np.ndarray, wt: np.ndarray, iterations: int = HUBER_ITERATIONS) -> np.ndarray:
    """Huber weights of the least squares y ~ x under the weights ``wt`` (a robust M-estimate by
    iteratively reweighted least squares, ``iterations`` updates from all ones): h = min(1, HUBER_K s / |r|),
    s = 1.4826 x the median |r| over the samples with wt > 0. In the torque balance a few samples carry
    most of the residual where a detent catches and releases the motor (the acceleration jumps and the
    derivative filter smears it), and in a block set with little crawl they drown the detent's
    repetition in the plain least squares (fifteenth session: gear 2522/6, cogging alone, the detent's
    share of the choice blocks' slow residual 0.04, of the fit blocks' 0.58)."""
    used = wt > 0
    h = np.ones_like(y)
    for _ in range(iterations):
        sw = np.sqrt(wt * h)
        r = y - x @ np.linalg.lstsq(x * sw[:, None], y * sw, rcond=None)[0]
        s = 1.4826 * float(np.median(np.abs(r[used]))) if used.any() else 0.0
        if s <= 0:
            return h
        a = np.abs(r) / (HUBER_K * s)
        h = np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))
    return h


def series_fit(th, w, acc, y, p: int, dt_s: float, harmonics: int, moving: np.ndarray,
               cutoff_share: float = CUTOFF_SHARE, robust: bool = False):
    """(share of the weighted residual removed, Fourier coefficients [sin, cos] x harmonics 1..h) of
    y on the nuisance columns [dw/dt, w, sgn w, 1] (a wrong inertia, viscous or Coulomb friction, a
    current offset) and the harmonics of p theta_m; weights ``moving`` / (1 + (p w / w_c)^2), the
    ripple at p w inside the derivative filter's pass band (``slow_weights``), times the Huber
    weights of the full fit when ``robust`` (``huber_weights``; the share then compares both fits
    under them). None when the weight is below MIN_WEIGHT or nothing is left to explain."""
    wt = slow_weights(w, p, dt_s, moving, cutoff_share)
    if wt.sum() < MIN_WEIGHT:
        return None
    nuis = nuisance(w, acc)
    full = np.column_stack([nuis, fourier(th, p, harmonics)])
    if robust:
        wt = wt * huber_weights(full, y, wt)
    sw = np.sqrt(wt)
    a0, yy = nuis * sw[:, None], y * sw
    r0 = yy - a0 @ np.linalg.lstsq(a0, yy, rcond=None)[0]
    a1 = full * sw[:, None]
    c = np.linalg.lstsq(a1, yy, rcond=None)[0]
    r1 = yy - a1 @ c
    ss0 = float(r0 @ r0)
    if ss0 <= 0:
        return None
    return 1.0 - float(r1 @ r1) / ss0, c[4:]


def slow_weights(w: np.ndarray, p: int, dt_s: float, moving: np.ndarray,
                 cutoff_share: float = CUTOFF_SHARE) -> np.ndarray:
    """``moving`` / (1 + (p w / w_c)^2), w_c = 2 pi ``cutoff_share`` / dt: the cogging ripple at p w
    inside the derivative filter's pass band."""
    return moving / (1.0 + (p * w / (2 * np.pi * cutoff_share / dt_s)) ** 2)


def nuisance(w: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """[dw/dt, w, sgn w, 1]: a wrong inertia, viscous or Coulomb friction, a current offset."""
    return np.column_stack([acc, w, np.sign(w), np.ones_like(w)])


def fourier(th: np.ndarray, p: int, harmonics: int) -> np.ndarray:
    """Columns sin(h p theta), cos(h p theta) for h = 1 .. ``harmonics``."""
    return np.column_stack([f(h * p * th) for h in range(1, harmonics + 1) for f in (np.sin, np.cos)])


def periodogram(data, drive, ranges: list[tuple[int, int]], runs: list[tuple[int, int]] | None = None,
                max_periods: int = MAX_PERIODS) -> list[tuple[float, int, float, float]]:
    """(share of the weighted torque residual removed, p, amplitude_nm, phase_rad) per period count
    p = 1 .. ``max_periods`` whose cogging the angle reading resolves, from the samples of
    ``ranges`` (each cut at run boundaries; the filters never cross one), best first. Empty when
    the log has no current or too few slow moving samples."""
    if not getattr(data, "has_current", True):
        return []
    rows = torque_rows(data, drive, ranges, runs)
    if rows is None:
        return []
    th, w, acc, _i, y, _c = rows
    step = reading_step(data.theta_rad) * drive.gear_ratio
    moving = moving_samples(w)
    out = []
    for p in range(1, max_periods + 1):
        if p * step > 0.5 * np.pi:  # the reading cannot place the motor within a quarter period
            break
        fit = series_fit(th, w, acc, y, p, data.dt_s, 1, moving)
        if fit is not None:
            share, c = fit
            out.append((share, p, float(np.hypot(c[0], c[1])), float(np.arctan2(c[1], c[0]))))
    return sorted(out, reverse=True)


def grid_seeds(fitter, specs, fixed, base, make) -> list[dict]:
    """Cogging is strongly non-linear in (periods, phase, amplitude): a detent torque that
    holds the motor at low speed is far from its small-amplitude linearisation. Per period
    count p a Gauss-Newton step on the linearised torque a sin(p th) + b cos(p th) gives an
    amplitude and a phase; that phase and 16 others are tried at that amplitude and at a few
    fixed shares of the stall torque. The best (p, amplitude, phase) of the three best
    period counts seed the local fits, and the periodogram's best period count (``fitter``: a
    motor_fit.EffectFitter, ``make``: its effect constructor)."""
    r0 = fitter.residual_vector(base)
    scale = specs[0].scale
    amp = 0.02 * scale
    # the torque balance's periodogram on the fit segments: a phase and an
    # amplitude per period count, and its best period count always seeds a local fit
    torque = {} if any(e.name == "backlash" for e in base) else {
        p: (a, ph) for _g, p, a, ph in periodogram(
            fitter.pred.data, fitter.pred.drive,
            fit_ranges(fitter.starts, fitter.pred.horizon, fitter.pred.warmup + SPEED_WINDOW),
            fitter.pred.data.run_ranges)}
    best_per_p = []
    for p in range(1, MAX_PERIODS + 1):
        cols = []
        for ph in (0.0, np.pi / 2):
            e = make("cogging_torque", {"amplitude_nm": amp, "phase_rad": ph}, {**fixed, "periods_per_rev": p})
            cols.append((fitter.residual_vector(base + (e,)) - r0) / amp)
        ab, *_ = np.linalg.lstsq(np.column_stack(cols), -r0, rcond=None)
        a_ls = float(np.clip(np.hypot(*ab), 0.01 * scale, 0.3 * scale))
        ph_ls = float(np.arctan2(ab[1], ab[0]))
        # the error is sharp in the phase (a detent torque off by d in phase errs by about
        # amplitude * d where the motor crawls): 16 phases, amplitudes 3-12 % of stall
        amps = {a_ls, 0.03 * scale, 0.06 * scale, 0.12 * scale}
        phases = [ph_ls, *(np.arange(16) * np.pi / 8)]
        if p in torque:
            amps.add(float(np.clip(torque[p][0], 0.01 * scale, 0.3 * scale)))
            phases.insert(0, torque[p][1])
        amps = sorted(amps)
        scored = []
        for a_nm in amps:
            for ph in phases:
                e = make("cogging_torque", {"amplitude_nm": a_nm, "phase_rad": ph}, {**fixed, "periods_per_rev": p})
                scored.append((fitter.error(base + (e,)), p, a_nm, float(ph)))
        best_per_p.append(min(scored))
    best_per_p.sort()
    seeds = best_per_p[:3]
    if torque:
        top = next(iter(torque))  # the periodogram's best period count (dicts keep its order)
        seeds += [b for b in best_per_p[3:] if b[1] == top]
    return [{"periods_per_rev": p, "_x0": [a / scale, ph]} for _, p, a, ph in seeds]
