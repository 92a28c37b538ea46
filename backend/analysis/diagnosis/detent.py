"""Cogging found from the torque balance on held-out blocks (issue 12, sixth session).

The short-horizon predictor is a poor judge of cogging: where the motor is caught in a detent or
just escapes one, a 0.1 s prediction's error depends sharply on the detent's phase and amplitude
(an amplitude 15 % low lets the predicted motor escape where the real one is held), so the
prediction error is rough in the cogging's parameters, its minimum on the fit blocks is not at
the true detent torque, and a detent torque with a second or third harmonic (every real one has
them) is fitted with a wrong phase. Measured on bench 460/13 (cogging alone, second harmonic
0.17): the true detent torque removes 79 % of the choice blocks' prediction error, the fitted one
32 %, with t = 1.0 (not significant); without the harmonic in the generator the fit finds it.

The torque balance is local in time and needs no prediction. At each sample
y = J dw/dt + b w - K_T i (``cogging.torque_rows``) is the torque the drive model leaves
unexplained, T_cog(theta_m) minus friction (J dw/dt = K_T i - b w + T_cog - T_fric, the
kernel's motor equation). The test:

1. on the **fit blocks**, per period count p (the angle reading must place the motor within a
   quarter period), a weighted least squares of y on nuisance columns [dw/dt, w, sgn w, 1] (a
   wrong inertia, viscous or Coulomb friction, a current offset) and a Fourier series of
   harmonics 1-3 of p theta_m; the p whose series removes the largest share of the weighted
   residual is chosen, with its coefficients: a detent torque T_hat(theta_m);
2. on the **choice blocks** (never seen by step 1), y is regressed on the same nuisance columns
   (refitted there) and beta T_hat(theta_m): a real detent torque repeats with the motor angle, so
   beta is near 1; a chance fit of step 1 (noise, friction, a speed-dependent error aliased onto
   one period) does not carry to other blocks, and beta is near 0. Its standard error is
   cluster-robust over stretches of 0.05 s (the residual is correlated in time).

Weights as in ``cogging.periodogram``: moving samples only (at standstill the torque can be
anything inside the static band) and 1 / (1 + (p w / w_c)^2) (the ripple at p w must lie in the
derivative filter's pass band, where inertia does not filter it out of the measured acceleration),
with the corner ``WEIGHT_CUTOFF_SHARE`` (thirteenth session); both steps' least squares are robust
M-estimates under Huber's weights on top of these (``cogging.huber_weights``, fifteenth session: where a detent
catches and releases the motor a few samples carry most of the residual).

Cogging is found when step 1's share is at least ``MIN_SHARE``, beta lies in ``BETA_RANGE`` and
its t is at least ``MIN_T`` — or, crossed (``_crossed``: step 1 at the same p on the choice blocks,
step 2 on the fit blocks, the two tests together), the mean beta lies in ``BETA_RANGE`` and the
combined t is at least ``CROSSED_T`` (its bar set in the seventh session: see ``CROSSED_T``) — or,
when neither passes, the crossed test at every period count (``_scan``, eighth session, with a higher
bar and a veto on unrelated period counts; ``found_by`` "scan" in the report). The
forward test's thresholds were set on seeds 440-442, 450-452, 460-462, 540-542, 550-552 and
560-562 (324 cases, 43 with cogging; with the model file's drive: at a share of 0.1 to 0.3 no
false alarm, the nearest cases without cogging that pass the beta and t tests have shares 0.095
and 0.043), then MIN_SHARE lowered from 0.3 to 0.15 after fresh seed 580 case 1 (true period 13,
share 0.17, beta 1.7, t 10) (docs/diagnosis.md). Cogging is then reported as found with that
evidence, like an encoder grid, whether or not it moves the prediction error.

With the detent established, the same two steps read the dry-friction law beside it
(``friction_law``, seventh session): a Stribeck breakaway column chosen on the fit blocks and
tested on the choice blocks beside the fixed detent torque; without a breakaway there, a
Stribeck curve the predictions chose is reported as a Coulomb level (``law_beside_detent``).
"""

from __future__ import annotations

import numpy as np

from .cogging import (
    MAX_PERIODS,
    MIN_WEIGHT,
    fourier,
    huber_weights,
    moving_samples,
    nuisance,
    series_fit,
    slow_weights,
    torque_rows,
)
from .quant import reading_step

HARMONICS = 3
MIN_SHARE = 0.15
BETA_RANGE = (0.5, 2.0)
MIN_T = 4.0
CLUSTER_S = 0.05
# the weights' corner 2 pi 0.05 / dt (25 Hz at 500 Hz), not the start point's 0.03 (cogging.CUTOFF_SHARE;
# 13th session): the cubic 9-sample Savitzky-Golay second derivative keeps 0.95 of an acceleration
# ripple at 0.03 / dt and still 0.87 at 0.05 / dt (0.56 at 0.1 / dt), so motion up to ~1.7 times faster
# carries the detent into the torque balance nearly whole, and in a 6 s log the crawl that the held-out
# blocks need is scarce (twelfth session: 5 of 19 cogging misses had too few slow samples there).
# On the 756 captured tuning logs of seeds bench 1800-1872, gear 1900-1972 (docs/runs/s13, cutoff.py):
# cogging found 70 -> 75 of 107, false alarms 0 -> 0 of 649; at 0.08: 70 of 107.
WEIGHT_CUTOFF_SHARE = 0.05


def resolved_periods(step_motor_rad: float) -> int:
    """The largest period count (at most MAX_PERIODS) whose detent the angle reading places within a
    quarter period: p step <= pi / 2."""
    return int(min(MAX_PERIODS, np.floor(0.5 * np.pi / max(step_motor_rad, 1e-12))))


def _choose(rows, dt_s: float, step_motor_rad: float):
    """Step 1 on the fit blocks: (share, p, Fourier coefficients) of the best period count."""
    th, w, acc, _i, y, _c = rows
    moving = moving_samples(w)
    best = None
    for p in range(1, resolved_periods(step_motor_rad) + 1):
        fit = series_fit(th, w, acc, y, p, dt_s, HARMONICS, moving, WEIGHT_CUTOFF_SHARE, robust=True)
        if fit is not None and (best is None or fit[0] > best[0]):
            best = (fit[0], p, fit[1])
    return best


def _last_beta(x: np.ndarray, yy: np.ndarray, cid: np.ndarray, used: np.ndarray) -> tuple[float, float, float]:
    """(beta of the last column, its cluster-robust standard error, share of the residual it
    removes) of the least squares yy ~ x; clusters ``cid`` over the ``used`` samples."""
    sc = np.sqrt(np.mean(x**2, axis=0))
    sc[sc == 0] = 1.0
    xs = x / sc  # columns of like size: the torque is ~1e-4 N m, the acceleration ~1e5 rad/s^2
    bs = np.linalg.lstsq(xs, yy, rcond=None)[0]
    r = yy - xs @ bs
    r0 = yy - xs[:, :-1] @ np.linalg.lstsq(xs[:, :-1], yy, rcond=None)[0]
    bread = np.linalg.pinv(xs.T @ xs)
    meat = np.zeros((xs.shape[1], xs.shape[1]))
    for g in np.unique(cid[used]):
        m = cid == g
        v = xs[m].T @ r[m]
        meat += np.outer(v, v)
    cov = bread @ meat @ bread
    return (float(bs[-1] / sc[-1]), float(np.sqrt(max(cov[-1, -1], 1e-300)) / sc[-1]),
            1.0 - float(r @ r) / max(float(r0 @ r0), 1e-300))


def _held_out(rows, p: int, coef: np.ndarray, dt_s: float) -> dict[str, float] | None:
    """Step 2 on the choice blocks: beta of the fixed detent torque, its cluster-robust t, and the
    share of the weighted residual it removes there."""
    th, w, acc, _i, y, cid = rows
    wt = slow_weights(w, p, dt_s, moving_samples(w), WEIGHT_CUTOFF_SHARE)
    if wt.sum() < MIN_WEIGHT:
        return None
    x = np.column_stack([nuisance(w, acc), fourier(th, p, HARMONICS) @ coef])
    wt = wt * huber_weights(x, y, wt)  # robust: see cogging.huber_weights
    sw = np.sqrt(wt)
    beta, se, share = _last_beta(x * sw[:, None], y * sw, cid, wt > 0)
    return {"beta": beta, "t": beta / se, "share_choice": share, "clusters": float(len(np.unique(cid[wt > 0])))}


# the crossed test's bar (seventh session, on the 486 tuning cases without cogging of seeds 640-652,
# 660-692, 740-752, 760-792 with the model file's drive: crossed t at most 4.7 where the share and the
# scale passed, /work/notes/s7/xfit.py; true detents the forward test missed: 6.7 to 14.9)
CROSSED_T = 5.0


def _fit_and_test(train_rows, test_rows, p: int, dt_s: float):
    """Harmonics 1-3 of p theta_m fitted on ``train_rows`` (``series_fit``), their fixed detent
    torque tested on ``test_rows`` (``_held_out``): (share on the train rows, coefficients, held-out
    figures), or None when a side is too short."""
    th, w, acc, _i, y, _c = train_rows
    fit = series_fit(th, w, acc, y, p, dt_s, HARMONICS, moving_samples(w), WEIGHT_CUTOFF_SHARE, robust=True)
    held = _held_out(test_rows, p, fit[1], dt_s) if fit is not None else None
    return None if held is None else (fit[0], fit[1], held)


def _cross_fields(held: dict, back: dict) -> dict[str, float]:
    """The two directions' held-out tests together: mean scale, t summed / sqrt 2."""
    return {"beta_reverse": back["beta"], "t_reverse": back["t"], "beta_crossed": 0.5 * (held["beta"] + back["beta"]),
            "t_crossed": float((held["t"] + back["t"]) / np.sqrt(2.0))}


def _crossed(fit_rows, score_rows, p: int, held: dict, dt_s: float) -> dict[str, float]:
    """The detent test with the blocks' roles swapped at the period count p chosen on the fit blocks:
    harmonics 1-3 fitted on the choice blocks predict the fit blocks' residual (``beta_reverse``,
    ``t_reverse``), and both held-out tests together (mean scale, t summed / sqrt 2). A detent
    torque fitted on a few slow crossings carries their noise, which shrinks its held-out scale
    below 1 (fresh 680/15, true period 7: forward scale 0.45, t 3.4; crossed 1.96, t 10.3); under
    no detent the two directions' fits are independent noise. {} when a side is too short."""
    back = _fit_and_test(score_rows, fit_rows, p, dt_s)
    return {} if back is None else _cross_fields(held, back[2])


# the scan's bars (eighth session), set on the tuning logs of seeds 660-692 and 760-792 (432) and
# 440-482, 540-582, 620-652, 720-752 (756), with the model file's drive (/work/notes/s8/xfit2.py,
# xrule.py): beside the forward and crossed tests the scan found 12 more of 165 true detents and
# flagged 1 of 1023 logs without one (gear 751/12, Stribeck + inertia, p 15, t 4.7 and 4.9)
SCAN_T = 6.0  # crossed t at the passing period count
SCAN_MIN_T = 3.0  # each direction's held-out t
SCAN_MIN_SHARE = 0.05  # each direction's fit removes at least this share (the larger one MIN_SHARE)
SCAN_MIN_BETA = 0.3  # each direction's held-out scale


def _scan(fit_rows, score_rows, dt_s: float, step_motor_rad: float) -> dict[str, float] | None:
    """The crossed test at every period count, not only at the one the fit blocks chose: the fit
    blocks' largest share picks a wrong p where a few slow crossings carry a chance pattern (eighth
    session: tuning 681/9, true period 9, share 0.13 on the fit blocks and 0.76 on the choice blocks;
    760/2, 762/7, 790/11 chose another p). At each p, harmonics 1-3 fitted on either block set
    predict the other's residual; p passes when the larger share is at least ``MIN_SHARE``, the
    smaller ``SCAN_MIN_SHARE``, each direction's scale at least ``SCAN_MIN_BETA`` and its t at least
    ``SCAN_MIN_T``, the mean scale lies in ``BETA_RANGE`` and the crossed t (summed / sqrt 2) is at
    least ``SCAN_T`` — a bar above the crossed test's, for the best of up to 16 period counts. A
    detent torque repeats at one period count (and so at its divisors and multiples, through its
    harmonics); a pattern that passes at period counts unrelated to each other is not one (tuning
    461/15, inertia + play: p 6, 8 and 11 passed). The passing p with the largest t when every
    passing p divides it or is a multiple of it, else None."""
    lo, hi = BETA_RANGE
    passing = []
    for p in range(1, resolved_periods(step_motor_rad) + 1):
        fwd, rev = _fit_and_test(fit_rows, score_rows, p, dt_s), _fit_and_test(score_rows, fit_rows, p, dt_s)
        if fwd is None or rev is None:
            continue
        shares, (held, back) = (fwd[0], rev[0]), (fwd[2], rev[2])
        cross = _cross_fields(held, back)
        if (max(shares) >= MIN_SHARE and min(shares) >= SCAN_MIN_SHARE
                and min(held["beta"], back["beta"]) >= SCAN_MIN_BETA and min(held["t"], back["t"]) >= SCAN_MIN_T
                and lo <= cross["beta_crossed"] <= hi and cross["t_crossed"] >= SCAN_T):
            passing.append({"periods_per_rev": p, "coef": fwd[1], "share_fit": shares[0],
                            "share_scan_choice": shares[1], "beta_scan": cross["beta_crossed"],
                            "t_scan": cross["t_crossed"], "held": held, "cross": cross})
    if not passing:
        return None
    best = max(passing, key=lambda c: c["t_scan"])
    b = best["periods_per_rev"]
    return best if all(b % c["periods_per_rev"] == 0 or c["periods_per_rev"] % b == 0 for c in passing) else None


# Stribeck velocities tried for the breakaway hump (motor shaft; the catalog's law, thesis eq 4.16)
HUMP_VELOCITIES_RAD_S = np.geomspace(5.0, 400.0, 16)
# the choice between the two laws is a nested test of one more column beside a friction already
# there, held to the second effect's t (ranking.SINGLE_T), not the detent's 4 (a detection over 16
# period counts); set on tuning cases: Coulomb + cogging gave t -3.0 to 0.7 (670/15, 672/7, 670/12,
# 632/3), Stribeck + cogging 0.7, 2.2 and 2.8 (gear 750/14, bench 450/12, gear 731/8)
HUMP_T = 2.0


def _hump(w: np.ndarray, v: float) -> np.ndarray:
    """The friction a Stribeck breakaway adds to a Coulomb level, per unit of f_max - f_k (eq 4.16),
    with the sign of the torque balance's residual y = T_cog - T_fric."""
    return -np.sign(w) * np.exp(-((w / v) ** 2))


def friction_law(fit_rows, score_rows, p: int) -> dict[str, float | str]:
    """Which dry-friction law the torque balance shows beside an established detent torque of p
    periods per motor turn: a detent that holds the motor and lets it go looks like breakaway to a
    short-horizon prediction whose own cogging fit is rough (seventh session: Coulomb + cogging
    reported as Stribeck + cogging on fresh 670/15 and 672/7, cogging alone as Stribeck + cogging on
    670/12), but in the torque balance the detent is its own column. On the fit blocks the
    Stribeck velocity is chosen (``HUMP_VELOCITIES_RAD_S``) for a breakaway column beside the
    nuisance columns (Coulomb's sgn w among them) and the detent's harmonics 1-3; on the choice
    blocks the breakaway's beta is tested beside the nuisance columns and the fixed detent torque
    (cluster-robust t, as the detent's). Moving samples, unweighted: the breakaway acts at low
    speed, which the cogging weights favour too. ``friction_law`` is "stribeck_friction" when t >=
    ``HUMP_T`` and beta > 0, else "coulomb_friction" (used one way only: ``law_beside_detent``)."""
    th, w, acc, _i, y, _c = fit_rows
    moving = moving_samples(w).astype(float)
    base = np.column_stack([nuisance(w, acc), fourier(th, p, HARMONICS)]) * moving[:, None]
    yy = y * moving
    best = None
    for v in HUMP_VELOCITIES_RAD_S:
        x = np.column_stack([base, _hump(w, v) * moving])
        c = np.linalg.lstsq(x, yy, rcond=None)[0]
        r = yy - x @ c
        if best is None or float(r @ r) < best[0]:
            best = (float(r @ r), float(v), c[len(c) - 1 - 2 * HARMONICS:-1])
    _, v, coef = best
    th, w, acc, _i, y, cid = score_rows
    moving = moving_samples(w)
    mf = moving.astype(float)[:, None]
    x = np.column_stack([nuisance(w, acc), fourier(th, p, HARMONICS) @ coef, _hump(w, v)]) * mf
    beta, se, _ = _last_beta(x, y * mf[:, 0], cid, moving)
    law = "stribeck_friction" if beta > 0 and beta / se >= HUMP_T else "coulomb_friction"
    return {"friction_law": law, "breakaway_t": beta / se, "breakaway_nm": beta, "stribeck_velocity_rad_s": v}


def law_beside_detent(found: list[str], detent: dict, fitted: set[str]) -> tuple[list[str], str]:
    """``found`` with a Stribeck curve replaced by a Coulomb level when, beside the detent, the torque
    balance shows no breakaway (``friction_law``, when Coulomb was fitted); and a warning ("" when
    nothing changed). One way only: on the tuning seeds' cogging logs without any friction the
    breakaway column reached t >= 2 in 15 of 93 (slow samples near a stop, where the derivative
    filter smears the detent's catch, look like a hump), so the torque balance may veto a breakaway
    the predictions chose, not promote one they did not."""
    if detent.get("friction_law") != "coulomb_friction" or "stribeck_friction" not in found \
            or "coulomb_friction" not in fitted:
        return found, ""
    return [("coulomb_friction" if f == "stribeck_friction" else f) for f in found], (
        f"stribeck_friction replaced by coulomb_friction: beside the detent torque the torque balance shows no "
        f"breakaway at low speed (t = {detent['breakaway_t']:.1f} on the choice blocks, needs >= {HUMP_T:g}); a "
        "detent that holds the motor looks like breakaway to a short-horizon prediction")


def detent_evidence(fit_data, fit_ranges, score_data, score_ranges, drive) -> dict[str, float | str]:
    """Whether the log shows a detent torque (module docstring): ``found`` "yes" / "no", with the
    period count, the fundamental's amplitude and phase (T = A sin(p theta_m + phase), the sign of
    sim/effects.py ``CoggingTorque``), the two steps' figures and a sentence of evidence."""
    if not (getattr(fit_data, "has_current", True) and getattr(score_data, "has_current", True)):
        return {"found": "no", "reason": "needs current_a: the torque balance reads the motor torque from the current"}
    fit_rows = torque_rows(fit_data, drive, fit_ranges, fit_data.run_ranges, CLUSTER_S)
    score_rows = torque_rows(score_data, drive, score_ranges, score_data.run_ranges, CLUSTER_S)
    if fit_rows is None or score_rows is None:
        return {"found": "no", "reason": "blocks too short for the torque balance"}
    step = reading_step(fit_data.theta_rad) * drive.gear_ratio
    if resolved_periods(step) == 0:  # not even one detent period per motor turn can be placed within a quarter
        return {"found": "no", "not_identifiable": "yes", "reading_step_motor_rad": float(step),
                "max_periods_resolved": 0.0,
                "reason": f"{_reading_text(step, drive.gear_ratio)}: more than a quarter of a detent period at any "
                          "period count, so a detent torque cannot be placed from this reading"}
    chosen = _choose(fit_rows, fit_data.dt_s, step)
    if chosen is None:
        return {"found": "no", "reason": "too few slow moving samples in the fit blocks (a detent shows where the "
                                         "motor crawls: slow ramps through zero speed)"}
    share, p, coef = chosen
    held = _held_out(score_rows, p, coef, score_data.dt_s)
    if held is None:
        return {"found": "no", "reason": "too few slow moving samples in the held-out blocks", "periods_per_rev": p,
                "share_fit": share}
    lo, hi = BETA_RANGE
    found = share >= MIN_SHARE and lo <= held["beta"] <= hi and held["t"] >= MIN_T
    cross = _crossed(fit_rows, score_rows, p, held, fit_data.dt_s)
    found = found or (share >= MIN_SHARE and bool(cross) and lo <= cross["beta_crossed"] <= hi
                      and cross["t_crossed"] >= CROSSED_T)
    scan = None if found else _scan(fit_rows, score_rows, fit_data.dt_s, step)
    if scan is not None:  # another period count passes the crossed test at the scan's bar
        found, p, coef, share, held, cross = (True, scan["periods_per_rev"], scan["coef"], scan["share_fit"],
                                              scan["held"], scan["cross"])
    out: dict[str, float | str] = {
        "found": "yes" if found else "no", "periods_per_rev": float(p), "amplitude_nm": float(np.hypot(*coef[:2])),
        "phase_rad": float(np.arctan2(coef[1], coef[0])), "share_fit": share, **held, **cross}
    both = (f"; crossed (fitted on the choice blocks at p = {p}, tested on the fit blocks: scale "
            f"{cross['beta_reverse']:.2f}, t = {cross['t_reverse']:.1f}), together scale {cross['beta_crossed']:.2f}, "
            f"t = {cross['t_crossed']:.1f} (found when t >= {CROSSED_T:g})") if cross else ""
    out["evidence"] = (
        f"the torque-balance residual repeats {p} times per motor turn: a detent torque fitted on the fit blocks "
        f"(harmonics 1-{HARMONICS}, {100 * share:.0f} % of their slow-motion residual) predicts the held-out choice "
        f"blocks' residual with scale {held['beta']:.2f} (t = {held['t']:.1f} over {int(held['clusters'])} stretches "
        f"of {CLUSTER_S:g} s; found when share >= {MIN_SHARE:g}, scale in [{lo:g}, {hi:g}], t >= {MIN_T:g}){both}")
    if scan is not None:
        out.update(found_by="scan", share_scan_choice=scan["share_scan_choice"], beta_scan=scan["beta_scan"],
                   t_scan=scan["t_scan"])
        out["evidence"] += (f"; found by the scan over period counts: at p = {p} both directions' fits carry to the "
                            f"other blocks (scale {scan['beta_scan']:.2f}, t = {scan['t_scan']:.1f}, found when t >= "
                            f"{SCAN_T:g})")
    if found:
        out.update(friction_law(fit_rows, score_rows, p))
    p_max = resolved_periods(step)
    if not found and p_max < MAX_PERIODS:  # a detent of more periods per turn is not placed from this reading
        out.update(reading_step_motor_rad=float(step), max_periods_resolved=float(p_max),
                   reason=f"no detent torque at up to {p_max} periods per motor turn; more periods cannot be placed "
                          f"from this reading ({_reading_text(step, drive.gear_ratio)})")
    return out


def _reading_text(step: float, gear_ratio: float) -> str:
    """The angle reading's step at the motor and what a detent of p periods per motor turn needs
    (a step of at most a quarter period, pi / (2 p))."""
    return (f"the angle reading's step is {step:.3g} rad at the motor ({step / gear_ratio:.4g} rad at the head "
            f"through the {gear_ratio:g}:1 gear); p detents per motor turn need a step of at most pi / (2 p): an "
            f"encoder on the motor, or at the head at least 4 p x {gear_ratio:g} counts per turn "
            f"({4 * gear_ratio:.0f} for p = 1)")
