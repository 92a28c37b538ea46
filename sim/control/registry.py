"""``make_controller(name, **options)``: the named controllers of the controllers issue.

Names (a contract): pid_zn (Table 4.1), pid_itae (Table 4.2), pid_itae_ff (Table 4.2 + constant
friction feed-forward, §4.2.4), pid_optimal_itae (Table 4.4, eq 4.8-4.10, with its Chebyshev II
prefilter), lqi (eq 4.26-4.31, dlqr), lqi_ff (lqi + Stribeck friction feed-forward, current
filter, error shaping §4.3.4, state prefilter), best (our design, sim/control/best.py) and
velocity (constant-speed sweeps, §4.3.3). Options are passed to the constructor.
"""

from __future__ import annotations

from scipy import signal

from sim.control.base import Controller
from sim.control.best import BestController
from sim.control.filters import SosFilter
from sim.control.friction import ConstantFrictionFF, StribeckFrictionFF
from sim.control.lqi import LQIController
from sim.control.pid import TABLE_4_1_ZN, TABLE_4_2_ITAE, TABLE_4_4_OPTIMAL_ITAE, CascadePID
from sim.control.velocity import VelocityController
from sim.params import CONTROL_RATE_HZ


def optimal_itae_prefilter() -> SosFilter:
    """§4.2.2's discrete prefilter: 'a more aggressive three-pole Chebyshev Type 2' low-pass
    (order and corner not printed). Ours: 3rd order, 40 dB stop band from 2 Hz (the bandwidth of
    eq 4.14's 2.5 rad/s pole, pushed to where the closed loop's RHP zero at 6.1 rad/s is
    attenuated), unit DC gain."""
    return SosFilter(signal.cheby2(3, 40.0, 2.0, btype="low", fs=CONTROL_RATE_HZ, output="sos"))


def _pid_zn(**o):
    return CascadePID(TABLE_4_1_ZN, name="pid_zn", **o)


def _pid_itae(**o):
    return CascadePID(TABLE_4_2_ITAE, name="pid_itae", **o)


def _pid_itae_ff(**o):
    o.setdefault("friction_ff", ConstantFrictionFF())
    return CascadePID(TABLE_4_2_ITAE, name="pid_itae_ff", **o)


def _pid_optimal_itae(**o):
    o.setdefault("prefilter", optimal_itae_prefilter())
    return CascadePID(TABLE_4_4_OPTIMAL_ITAE, name="pid_optimal_itae", **o)


def _lqi(**o):
    return LQIController(name="lqi", **o)


def _lqi_ff(**o):
    o.setdefault("friction_ff", StribeckFrictionFF())
    o.setdefault("use_current_filter", True)
    o.setdefault("error_shaping", True)
    o.setdefault("prefilter_omega_n_rad_s", 12.0)
    return LQIController(name="lqi_ff", **o)


def _best(**o):
    return BestController(name="best", **o)


def _velocity(**o):
    return VelocityController(name="velocity", **o)


_FACTORIES = {
    "pid_zn": _pid_zn,
    "pid_itae": _pid_itae,
    "pid_itae_ff": _pid_itae_ff,
    "pid_optimal_itae": _pid_optimal_itae,
    "lqi": _lqi,
    "lqi_ff": _lqi_ff,
    "best": _best,
    "velocity": _velocity,
}
CONTROLLER_NAMES: tuple[str, ...] = tuple(_FACTORIES)


def make_controller(name: str, **options) -> Controller:
    try:
        factory = _FACTORIES[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLER_NAMES)}") from None
    return factory(**options)
