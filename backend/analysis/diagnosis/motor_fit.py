"""Fitting the catalog effects to a ``dc_motor_gear`` log by repeated short-horizon prediction.

Each effect has a small specification: its free continuous parameters (with a typical scale and
bounds derived from the log), the parameters held fixed, and for discrete parameters a grid.
Continuous parameters are fitted with ``scipy.optimize.least_squares`` on the normalised
prediction residuals of the fit segments only; the 1-sigma uncertainty is the cluster-robust
(sandwich) covariance with one cluster per prediction segment, because residuals inside a
segment are strongly correlated. Grid parameters report half a grid step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from sim.effects import make_effect

from .cogging import grid_seeds
from .motor import Predictor
from .motor_data import resolution_rad


@dataclass
class Fit:
    names: tuple[str, ...]
    params: dict[str, dict[str, float | str]]
    uncertainty: dict[str, dict[str, float]]
    fit_error: float
    effects: tuple = field(default_factory=tuple)
    drive: object = None  # the drive refitted beside the effect (DriveParams), None: as given
    drive_scales: dict = field(default_factory=dict)
    # free parameters that ended at a bound of their range other than 0 (the effect's absence):
    # the data wanted a value outside the physical range, the estimate is not identified
    at_bound: dict[str, tuple[str, ...]] = field(default_factory=dict)
    note: str = ""  # why a fit without effects is not reported (ranking.immaterial)


@dataclass
class ParamSpec:
    name: str
    scale: float
    lo: float
    hi: float
    starts: tuple[float, ...]  # in units of scale


def top_motor_speed_rad_s(pred: Predictor) -> float:
    """The log's largest motor speed: the causal speed estimate at the head times the gear ratio."""
    return float(np.max(np.abs(pred.data.speed_causal_rad_s))) * pred.drive.gear_ratio


def _scales(pred: Predictor) -> dict[str, float]:
    d, p = pred.data, pred.drive
    v_max = float(np.max(np.abs(d.voltage_v)))
    return {
        "v_max": v_max,
        "torque": p.torque_constant_nm_per_a * v_max / p.resistance_ohm,  # stall torque at v_max
        "w_motor": top_motor_speed_rad_s(pred) + 1e-9,
        "i_max": float(np.max(np.abs(d.current_a))),
    }


def continuous_specs(name: str, pred: Predictor) -> tuple[list[ParamSpec], dict[str, float | str]]:
    """Free parameters and fixed parameters of an effect (grid effects return no free ones)."""
    s = _scales(pred)
    t, v = s["torque"], s["v_max"]
    if name == "coulomb_friction":
        return [ParamSpec("torque_nm", t, 0.0, 0.9 * t, (0.03, 0.15))], {}
    if name == "stribeck_friction":
        return [ParamSpec("coulomb_nm", t, 0.0, 0.9 * t, (0.03, 0.1)),
                ParamSpec("static_extra_nm", t, 0.0, 0.9 * t, (0.1, 0.3)),
                ParamSpec("stribeck_velocity_rad_s", s["w_motor"], 1e-3 * s["w_motor"], s["w_motor"],
                          (0.05, 0.2))], {"viscous_nm_s_per_rad": 0.0}
    if name in ("viscous_mismatch", "inertia_mismatch"):
        return [ParamSpec("scale", 1.0, 0.05, 20.0, (0.7, 1.5))], {}
    if name == "backlash":
        # a dead band between two inertias: the width, the head's share of the inertia and of the
        # viscous damping are free (the sensor side is a grid, ``_backlash_grid``)
        frac = pred.drive.head_inertia_fraction
        return [ParamSpec("width_head_rad", 1e-2, 0.0, 0.5, (0.2, 1.0)),
                ParamSpec("head_inertia_fraction", 1.0, 0.03, 0.9, (frac,)),
                ParamSpec("head_damping_fraction", 1.0, 0.0, 1.0, (frac,))], {}
    if name == "input_deadzone":
        return [ParamSpec("voltage_v", v, 0.0, 0.9 * v, (0.05, 0.15))], {}
    if name == "input_saturation":
        return [ParamSpec("limit_v", v, 0.05 * v, 1.2 * v, (0.6, 0.9))], {}
    if name == "current_sensor_offset":
        return [ParamSpec("offset_a", max(s["i_max"], 1e-6), -0.5 * s["i_max"], 0.5 * s["i_max"], (0.0,))], {}
    if name == "cogging_torque":
        return [ParamSpec("amplitude_nm", t, 0.0, 0.9 * t, (0.05,)),
                ParamSpec("phase_rad", 1.0, -4 * np.pi, 4 * np.pi, (0.0,))], {}
    return [], {}


def _effect_from(name: str, free: dict[str, float], fixed: dict[str, float | str]):
    kw = {**fixed, **free}
    if name == "stribeck_friction":
        kw["static_nm"] = kw["coulomb_nm"] + kw.pop("static_extra_nm")
    if name == "cogging_torque":
        kw["periods_per_rev"] = int(kw["periods_per_rev"])
    if name == "encoder_quantization":
        kw["counts_per_rev"] = int(kw["counts_per_rev"])
    return make_effect(name, **kw)


def grid_candidates(name: str, pred: Predictor) -> list[dict[str, float | str]]:
    """Discrete parameter sets to try (fixed per local fit)."""
    if name == "current_sensor_offset" and not pred.data.has_current:
        return []
    if name == "encoder_quantization" and getattr(pred, "speed_only", False):
        return []
    if name == "input_delay":
        h = pred.data.dt_s / pred.substeps
        return [{"delay_s": k * h} for k in range(0, 8 * pred.substeps + 1)]
    if name == "encoder_quantization":
        # The readings sit on a grid q (data-driven); the prediction error hardly depends on q
        # (sub-quantum angle estimate, mean reading = angle - q/2), so the grid itself decides
        # the count and the location: the one whose counts per turn come out an integer.
        q = resolution_rad(pred.data.theta_rad)
        if q <= 0:
            return []
        cands = [(2 * np.pi / q, "head"), (2 * np.pi / (q * pred.drive.gear_ratio), "motor")]
        cands = [(c, loc) for c, loc in cands if 2 <= c <= 2**24]
        if not cands:
            return []
        c, loc = min(cands, key=lambda cl: abs(cl[0] - round(cl[0])) / cl[0])
        return [{"counts_per_rev": int(round(c)), "location": loc}]
    if name == "cogging_torque":
        return [{"periods_per_rev": p} for p in range(1, 17)]
    return [{}]


class EffectFitter:
    """Fits single effects and pairs on the fit segments of one predictor."""

    def __init__(self, pred: Predictor, fit_starts: np.ndarray, tolerance: float = 0.0,
                 drive_keys: tuple[str, ...] = ()):
        self.pred = pred
        self.starts = fit_starts
        self.n_evals = 0
        self.diff_step = 1e-3
        self.tolerance = tolerance
        self.drive_keys = tuple(drive_keys) if tolerance > 0 else ()
        self.nominal_drive = pred.drive
        self.drive0 = pred.drive  # starting drive of every local fit (set after the drive refit)

    def _keys_for(self, names) -> tuple[str, ...]:
        """Drive parameters refitted beside effects ``names``: not those the effect itself scales."""
        skip = {"inertia_mismatch": "inertia_kg_m2", "viscous_mismatch": "viscous_damping_nm_s_per_rad"}
        return tuple(k for k in self.drive_keys if k not in {skip.get(n) for n in names})

    def residual_vector(self, effects) -> np.ndarray:
        self.n_evals += 1
        rt, ri = self.pred.residuals(effects, self.starts)
        return np.concatenate([rt, ri]) / np.sqrt(2 * rt.size)

    def error(self, effects) -> float:
        return float(np.sqrt(np.sum(self.residual_vector(effects) ** 2)))

    # ---- one local fit over the free parameters of one or more effects -------------------
    def _local(self, items, base=(), drive_free: bool = False):
        """items: list of (name, specs, fixed, x0 in scale units). Returns (effects, x, jac, cost);
        with ``drive_free`` the drive's parameters (``_keys_for``) are refitted too, their scales
        appended to x (within the tolerance around the model file's values); ``self.pred.drive``
        is left at the fitted drive."""
        sizes = [len(it[1]) for it in items]
        all_specs = [sp for it in items for sp in it[1]]
        keys = self._keys_for([it[0] for it in items]) if drive_free else ()
        n_eff = len(all_specs)

        def build(x):
            effs, pos = [], 0
            for (name, specs, fixed, _), n in zip(items, sizes, strict=True):
                free = {sp.name: float(x[pos + j] * sp.scale) for j, sp in enumerate(specs)}
                effs.append(_effect_from(name, free, fixed))
                pos += n
            if keys:
                self.pred.drive = scaled_drive(self.nominal_drive, dict(zip(keys, x[n_eff:], strict=True)))
            return tuple(base) + tuple(effs)

        x0 = np.concatenate([np.asarray(it[3], float) for it in items]) if all_specs else np.zeros(0)
        lo = np.array([sp.lo / sp.scale for sp in all_specs])
        hi = np.array([sp.hi / sp.scale for sp in all_specs])
        if keys:
            d0 = np.array([getattr(self.drive0, k) / getattr(self.nominal_drive, k) for k in keys])
            x0 = np.concatenate([x0, d0])
            lo = np.concatenate([lo, np.full(len(keys), 1 - self.tolerance)])
            hi = np.concatenate([hi, np.full(len(keys), 1 + self.tolerance)])
        if not x0.size:
            effs = build(x0)
            return effs, x0, None, 0.5 * self.error(effs) ** 2
        x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
        res = least_squares(lambda x: self.residual_vector(build(x)), x0, bounds=(lo, hi),
                            diff_step=self.diff_step, xtol=1e-4, ftol=1e-5, max_nfev=60)
        return build(res.x), res.x, res.jac, res.cost

    def _uncertainty(self, items, x, jac) -> dict[str, dict[str, float]]:
        out: dict[str, dict[str, float]] = {}
        if jac is None or jac.size == 0:
            return out
        r = self.residual_vector(self._rebuild(items, x))
        h, n_seg = self.pred.horizon, len(self.starts)
        jt = jac.reshape(2, n_seg, h, -1).transpose(1, 0, 2, 3).reshape(n_seg, 2 * h, -1)
        rt = r.reshape(2, n_seg, h).transpose(1, 0, 2).reshape(n_seg, 2 * h)
        bread = np.linalg.pinv(jac.T @ jac)
        meat = sum(np.outer(jt[s].T @ rt[s], jt[s].T @ rt[s]) for s in range(n_seg))
        cov = bread @ meat @ bread
        pos = 0
        for name, specs, _fixed, _ in items:
            out[name] = {sp.name: float(np.sqrt(max(cov[pos + j, pos + j], 0.0)) * sp.scale)
                         for j, sp in enumerate(specs)}
            pos += len(specs)
        keys = self._keys_for([it[0] for it in items])
        if jac.shape[1] == pos + len(keys) and keys:
            out["drive"] = {k: float(np.sqrt(max(cov[pos + j, pos + j], 0.0)) * getattr(self.nominal_drive, k))
                            for j, k in enumerate(keys)}
        return out

    def _rebuild(self, items, x):
        effs, pos = [], 0
        for name, specs, fixed, _ in items:
            free = {sp.name: float(x[pos + j] * sp.scale) for j, sp in enumerate(specs)}
            effs.append(_effect_from(name, free, fixed))
            pos += len(specs)
        keys = self._keys_for([it[0] for it in items])
        if len(x) == pos + len(keys) and keys:
            self.pred.drive = scaled_drive(self.nominal_drive, dict(zip(keys, x[pos:], strict=True)))
        return tuple(effs)

    def _drive_result(self, items, x) -> tuple[object, dict[str, float]]:
        keys = self._keys_for([it[0] for it in items])
        n_eff = sum(len(it[1]) for it in items)
        if len(x) == n_eff + len(keys) and keys:
            sc = dict(zip(keys, (float(v) for v in x[n_eff:]), strict=True))
            return scaled_drive(self.nominal_drive, sc), sc
        return self.pred.drive, {}

    # ---- single effects -------------------------------------------------------------------
    def fit_single(self, name: str, base: tuple = ()) -> Fit:
        """Fit one effect; ``base``: effects held fixed on top of the nominal model."""
        self.pred.drive = self.drive0
        specs, fixed = continuous_specs(name, self.pred)
        grid = grid_candidates(name, self.pred)
        if not grid:
            return Fit((name,), {name: {}}, {}, self.error(base), (), self.drive0)
        if name == "cogging_torque":
            grid = self._cogging_grid(specs, fixed, base)
        if name == "backlash":
            grid = self._backlash_grid(specs, fixed, base)
        best = None
        for g in grid:
            fx = {**fixed, **{k: v for k, v in g.items() if k != "_x0"}}
            starts = [g["_x0"]] if "_x0" in g else _start_points(specs)
            for x0 in starts:
                self.pred.drive = self.drive0
                items = [(name, specs, fx, x0)]
                effs, x, jac, cost = self._local(items, base)
                if best is None or cost < best[3]:
                    best = (items, x, jac, cost, fx)
        items, x, jac, cost, fx = best
        items = [(name, specs, fx, x)]
        self.pred.drive = self.drive0
        effs = self._rebuild(items, x)
        drive = self.drive0
        params = {name: _public_params(effs[0])}
        unc = self._uncertainty(items, x, jac)
        if name == "stribeck_friction" and name in unc:
            unc[name]["static_nm"] = float(np.hypot(unc[name].pop("static_extra_nm"), unc[name]["coulomb_nm"]))
        if name == "input_delay":
            unc[name] = {"delay_s": 0.5 * self.pred.data.dt_s / self.pred.substeps}
        self.pred.drive = self.drive0
        return Fit((name,), params, unc, float(np.sqrt(2 * cost)), effs, drive, {})

    def _cogging_grid(self, specs, fixed, base=()) -> list[dict]:
        """Seeds of the cogging fit (``cogging.grid_seeds``)."""
        return grid_seeds(self, specs, fixed, base, _effect_from)

    def _backlash_grid(self, specs, fixed, base=()) -> list[dict]:
        """The error has a sharp minimum in the play width: a log grid of widths on each side of
        the play the angle sensor may read (motor or head), the head's shares at the drive's
        value; the best three (side, width) seed the local fits."""
        widths = np.geomspace(2e-4, 0.2, 31)
        frac = float(specs[1].starts[0])
        scored = []
        for sensor in ("motor", "head"):
            for w in widths:
                e = _effect_from("backlash", {"width_head_rad": w, "head_inertia_fraction": frac,
                                              "head_damping_fraction": frac}, {**fixed, "sensor": sensor})
                scored.append((self.error(base + (e,)), sensor, w))
        scored.sort(key=lambda s: s[0])
        return [{"sensor": sensor, "_x0": [w / specs[0].scale, frac, frac]} for _, sensor, w in scored[:3]]

    # ---- pairs ------------------------------------------------------------------------------
    def refine(self, fits: tuple[Fit, ...]) -> Fit:
        """Refit the effects of ``fits`` jointly, the drive's own parameters beside them
        (within the tolerance) when the fitter has drive keys."""
        items = []
        for f in fits:
            name = f.names[0]
            specs, fixed = continuous_specs(name, self.pred)
            pub = f.params[name]
            fx = {**fixed, **{k: v for k, v in pub.items() if k not in {sp.name for sp in specs}}}
            if name == "stribeck_friction":
                x0 = [pub["coulomb_nm"] / specs[0].scale, (pub["static_nm"] - pub["coulomb_nm"]) / specs[1].scale,
                      pub["stribeck_velocity_rad_s"] / specs[2].scale]
                fx.pop("static_nm", None)
            else:
                x0 = [float(pub[sp.name]) / sp.scale for sp in specs]
            items.append((name, specs, fx, x0))
        # the joint fit starts from the drive refitted beside the first effect
        keep = self.drive0
        self.drive0 = fits[0].drive or keep
        self.pred.drive = self.drive0
        try:
            effs, x, jac, cost = self._local(items, drive_free=bool(self.drive_keys))
        finally:
            self.drive0 = keep
        drive, dsc = self._drive_result(items, x)
        self.pred.drive = drive
        params = {e.name: _public_params(e) for e in effs}
        unc = self._uncertainty(items, x, jac)
        self.pred.drive = self.drive0
        return Fit(tuple(e.name for e in effs), params, unc, float(np.sqrt(2 * cost)), effs, drive, dsc,
                   at_bound=bounds_hit(items, x, unc))

    def fit_pair(self, a: Fit, b: Fit) -> Fit:
        return self.refine((a, b))


BOUND_SHARE = 1e-3


BOUND_SIGMA = 2.0
# a share of the inertia has a physical floor (a head is not weightless): there a value that cannot
# be told from the floor (within BOUND_SIGMA of its 1-sigma) is at it. Not for shape parameters
# such as a Stribeck velocity, whose wide uncertainty says nothing about the effect's presence.
SIGMA_BOUNDED = frozenset({"head_inertia_fraction"})


def bounds_hit(items, x, unc: dict | None = None) -> dict[str, tuple[str, ...]]:
    """Per effect, the free parameters at a bound of their range that is not 0 (a zero level or
    width is the effect's absence, not a limit of the data): within ``BOUND_SHARE`` of the range
    from it, or for ``SIGMA_BOUNDED`` within ``BOUND_SIGMA`` of their 1-sigma ``unc``."""
    out, pos = {}, 0
    for name, specs, _fixed, _ in items:
        hit = []
        for j, sp in enumerate(specs):
            v, lo, hi = float(x[pos + j]) * sp.scale, sp.lo, sp.hi
            sd = float((unc or {}).get(name, {}).get(sp.name, 0.0)) if sp.name in SIGMA_BOUNDED else 0.0
            tol = max(BOUND_SHARE * (hi - lo), BOUND_SIGMA * sd)
            if (lo != 0.0 and v <= lo + tol) or (hi != 0.0 and v >= hi - tol):
                hit.append(sp.name)
        pos += len(specs)
        if hit:
            out[name] = tuple(hit)
    return out


def _start_points(specs: list[ParamSpec]) -> list[list[float]]:
    if not specs:
        return [[]]
    n = max(len(sp.starts) for sp in specs)
    return [[sp.starts[min(i, len(sp.starts) - 1)] for sp in specs] for i in range(n)]


def _public_params(effect) -> dict[str, float | str]:
    # Effect.params() walks __dataclass_fields__, which also lists the ClassVar ``name``
    return {k: (v if isinstance(v, str) else float(v)) for k, v in effect.params().items() if k != "name"}


# ---- the drive's own parameters ---------------------------------------------------------------
DRIVE_KEYS = ("resistance_ohm", "torque_constant_nm_per_a", "inertia_kg_m2", "viscous_damping_nm_s_per_rad")


def scaled_drive(drive, scales: dict[str, float]):
    """The drive with R, K_T = K_e (one scale), J and b multiplied by ``scales``."""
    ch = {k: getattr(drive, k) * s for k, s in scales.items()}
    if "torque_constant_nm_per_a" in scales:
        ch["back_emf_constant_v_s_per_rad"] = drive.back_emf_constant_v_s_per_rad * scales["torque_constant_nm_per_a"]
    return drive.with_changes(**ch)


def refit_drive(fitter: EffectFitter, tolerance: float, keys=DRIVE_KEYS, base=(),
                identifiable: tuple[str, ...] = DRIVE_KEYS):
    """Least-squares refit of the drive's parameters on the fit segments, each within
    [1 - tolerance, 1 + tolerance] of the model file's value (the model is "roughly known").
    Sets ``fitter.pred.drive`` and returns (scales, 1-sigma of the scales, at_bound keys).
    Cluster-robust uncertainty as for the effects."""
    pred = fitter.pred
    keys = [k for k in keys if k in identifiable]
    if tolerance <= 0 or not keys:
        return {}, {}, []
    nominal = pred.drive

    def resid(x):
        pred.drive = scaled_drive(nominal, dict(zip(keys, x, strict=True)))
        return fitter.residual_vector(base)

    x0 = np.ones(len(keys))
    res = least_squares(resid, x0, bounds=(x0 - tolerance, x0 + tolerance), diff_step=1e-3, xtol=1e-4,
                        ftol=1e-5, max_nfev=40)
    scales = dict(zip(keys, (float(v) for v in res.x), strict=True))
    pred.drive = scaled_drive(nominal, scales)
    r = fitter.residual_vector(base)
    h, n_seg = pred.horizon, len(fitter.starts)
    jac = res.jac
    jt = jac.reshape(2, n_seg, h, -1).transpose(1, 0, 2, 3).reshape(n_seg, 2 * h, -1)
    rt = r.reshape(2, n_seg, h).transpose(1, 0, 2).reshape(n_seg, 2 * h)
    bread = np.linalg.pinv(jac.T @ jac)
    meat = sum(np.outer(jt[s].T @ rt[s], jt[s].T @ rt[s]) for s in range(n_seg))
    sd = np.sqrt(np.clip(np.diag(bread @ meat @ bread), 0, None))
    unc = dict(zip(keys, (float(v) for v in sd), strict=True))
    at_bound = [k for k, v in scales.items() if abs(abs(v - 1.0) - tolerance) < 1e-3 * max(tolerance, 1e-9)]
    return scales, unc, at_bound
