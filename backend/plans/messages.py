"""The message vocabulary plans yield to their runner (the transmitter/detector interface).

Each message is a small frozen dataclass; ``yield msg`` returns the runner's answer:

| message | answer |
|---|---|
| MoveTo(theta_rad) | None (command accepted; a ``move_done`` notice arrives later) |
| Sweep(omega_rad_s, end_rad) | None (``sweep_done`` arrives when the end is reached) |
| Stop() / Laser(on) / SetController(name, gains) / EStop() | None |
| Wait(dt_s) | Arrivals: everything that reached the host during the wait |
| WaitFor(kinds, timeout_s, detector=None) | Arrivals up to and including the first item of one of ``kinds`` |
|  | (or the timeout); ``detector=i``: only detector i's beam events match (notices always) |
| Now() | float: the runner's clock in s |
| Checkpoint() | None; raises Cancelled in the plan when the job is being cancelled |
| TakeRequests() | list of the operator's requests since the last ask (live jobs) |

Kinds are notice kinds (``move_done``, ``sweep_done``, ``fault``) and detector event kinds
(``entry``, ``exit``). With several detectors, beam events and PSD readings carry ``detector``
(0..N-1); ``Arrivals`` holds every detector's, and plans filter by ``r.detector``.
"""

from __future__ import annotations

from dataclasses import dataclass, field


class Cancelled(Exception):
    """Raised into a plan at a checkpoint when its job is cancelled."""


class DeviceUnavailable(Exception):
    """A condition, not a failure (STYLE.md 11): a device link is lost, or the device stopped moving on
    (no telemetry). The executor raises it; the job runner suspends the job (``waiting_for_device``),
    waits for the link to come back, and re-runs the plan from its last checkpoint (the last stored
    point). ``final``: the wait is over (``link_timeout_s``), the job fails with this reason."""

    def __init__(self, device: str, reason: str, since: float | None = None, final: bool = False):
        super().__init__(f"{device}: {reason}")
        self.device, self.reason, self.since, self.final = device, reason, since, final


class DeviceRebooted(Exception):
    """Thrown into a re-check plan's context (never raised by the executor): the device came back
    with a new session, its state is lost. ``detail``: which device and how it was detected."""


class DetectorLost(Exception):
    """The detector stopped answering or is not where the plan expected it."""


@dataclass(frozen=True)
class MoveTo:
    theta_rad: float


@dataclass(frozen=True)
class Sweep:
    omega_rad_s: float
    end_rad: float


@dataclass(frozen=True)
class Stop:
    pass


@dataclass(frozen=True)
class EStop:
    pass


@dataclass(frozen=True)
class Laser:
    on: bool


@dataclass(frozen=True)
class SetController:
    name: str
    gains: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Wait:
    dt_s: float


@dataclass(frozen=True)
class WaitFor:
    kinds: tuple[str, ...]
    timeout_s: float
    detector: int | None = None  # only this detector's beam events match (None: any); notices always match


def matches(msg: WaitFor, item) -> bool:
    """Does ``item`` (a notice or a beam event) end ``msg``? Both executors ask this."""
    if item.kind not in msg.kinds:
        return False
    return msg.detector is None or getattr(item, "detector", msg.detector) == msg.detector  # notices: no detector


@dataclass(frozen=True)
class Now:
    pass


@dataclass(frozen=True)
class Checkpoint:
    pass


@dataclass
class Arrivals:
    """What arrived at the host during a wait. Items are the sim/driver records:
    telemetry samples (t_s, theta_rad, theta_ref_rad, voltage_v, current_a, mode), notices
    (kind, t_s, theta_rad, detail), beam events (kind, t_true_s, t_detector_s, t_arrival_s,
    h_mm, v_mm, detector) and PSD readings (t_sample_s, t_arrival_s, h_mm, v_mm, on, detector)."""

    t_s: float
    telemetry: list = field(default_factory=list)
    notices: list = field(default_factory=list)
    events: list = field(default_factory=list)
    readings: list = field(default_factory=list)
    matched: object | None = None  # the item that ended a WaitFor, None on timeout

    def extend(self, other: Arrivals) -> None:
        self.t_s = other.t_s
        self.telemetry += other.telemetry
        self.notices += other.notices
        self.events += other.events
        self.readings += other.readings


# ---- job-level messages (handled by the job runner, not by a device) ----------------------


@dataclass(frozen=True)
class AskOperator:
    """Ask the operator to place the detector at a point; returns when they confirm. ``detector``:
    which detector goes there (live jobs; None: the only one). ``place`` False: a prompt that is no
    placement (loosen a bolt): the simulated operator only confirms."""

    point_index: int
    x_mm: float
    y_mm: float
    text: str
    detector: int | None = None
    place: bool = True


@dataclass(frozen=True)
class TakeRequests:
    """The operator's requests to a running job since the last ask (live jobs: stop, soft-foot
    check), oldest first, as dicts ``{"kind": "stop"}`` / ``{"kind": "soft_foot", "label": ...}``;
    the runner answers and forgets them."""


@dataclass(frozen=True)
class RecordPoint:
    """Persist one point's result, readings [(t_s, h_mm, v_mm)] and trace documents atomically."""

    index: int
    state: str
    values: dict
    readings: list
    documents: list
    attempts: int


@dataclass(frozen=True)
class Emit:
    """A live document for the stream (telemetry, progress); not persisted by itself."""

    document: dict


@dataclass(frozen=True)
class UpdateResult:
    """Merge ``values`` into the job's stored result now (e.g. a drift revisit), so that a
    restart does not lose it."""

    values: dict


def relay(plan, outgoing=None, incoming=None):
    """Run the sub-plan ``plan`` inside a plan: every message it yields goes out (through
    ``outgoing(msg)`` if given), every answer comes back to it (through ``incoming(answer)``);
    returns its value. An exception thrown in (Cancelled, RecheckPose) is forwarded to the
    sub-plan, so its clean-up (laser off in a ``finally``) runs and what it still yields goes out."""
    answer, thrown = None, None
    while True:
        try:
            msg = plan.send(answer) if thrown is None else plan.throw(thrown)
        except StopIteration as stop:
            return stop.value
        thrown = None
        try:
            answer = yield (msg if outgoing is None else outgoing(msg))
        except Exception as exc:  # forwarded; the sub-plan re-raises what it does not handle
            answer, thrown = None, exc
            continue
        if incoming is not None:
            answer = incoming(answer)
