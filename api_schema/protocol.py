"""Wire protocol between the service (host) and the devices: the transmitter (motor, encoder,
current sensor, laser) and up to 8 detectors (PSD), each on its own link. docs/protocol.md describes the framing; this
module holds the one pydantic model per message type (the frame's ``<type>`` field selects it).

A frame is one ASCII line::

    $LA,<version>,<sender>,<seq>,<t_us>,<type>,<json payload>*<CRC-16/CCITT-FALSE, 4 hex>\\r\\n

The payload is the model's fields without ``type`` (the header carries it). Every model forbids
unknown fields, so a typo is a clear fault rather than a silently ignored value. Times inside
payloads are in the sender's clock, integer microseconds (``*_us``); angles in rad.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from api_schema.live import MAX_DETECTORS

PROTOCOL_VERSION = 1
# detectors 0..MAX_DETECTORS-1: links and frame senders "det" (detector 0), "det1" .. "det7"
DETECTOR_NAMES = ("det", *(f"det{i}" for i in range(1, MAX_DETECTORS)))
SENDERS = ("host", "tx", *DETECTOR_NAMES)  # who wrote the frame: the service, the transmitter, a detector


def detector_name(index: int) -> str:
    """The link and frame sender of detector ``index``: "det" for 0 (as with one detector), "det<i>" after."""
    if not isinstance(index, int) or not 0 <= index < MAX_DETECTORS:
        raise ValueError(f"detector index {index!r}: detectors are numbered 0..{MAX_DETECTORS - 1}")
    return DETECTOR_NAMES[index]


def detector_index(name: str) -> int:
    """Inverse of ``detector_name``: "det" -> 0, "det3" -> 3; ValueError for any other name."""
    try:
        return DETECTOR_NAMES.index(name)
    except ValueError:
        raise ValueError(f"{name!r} is not a detector link; one of {', '.join(DETECTOR_NAMES)}") from None
TELEMETRY_BATCH = 25  # samples per telemetry frame at 500 Hz: 20 frames/s


class _Msg(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ---- answers (both devices) ---------------------------------------------------------------------
class Ack(_Msg):
    """The command with sequence number ``ack_seq`` was accepted."""

    type: Literal["ack"] = "ack"
    ack_seq: int = Field(ge=0)


class Nak(_Msg):
    """The command ``ack_seq`` was refused; ``error`` says why (the firmware's text)."""

    type: Literal["nak"] = "nak"
    ack_seq: int = Field(ge=0)
    error: str


class Fault(_Msg):
    """Unsolicited fault from either device (e_stop, battery_low, bad_frame, ...)."""

    type: Literal["fault"] = "fault"
    code: str
    detail: str = ""
    t_event_us: int
    theta_rad: float | None = None  # transmitter faults: the encoder angle at the fault


# ---- host -> either device ----------------------------------------------------------------------
class Hello(_Msg):
    """First command on a link; answered by the device's status (tx_status / det_status)."""

    type: Literal["hello"] = "hello"


class GetStatus(_Msg):
    type: Literal["get_status"] = "get_status"


# ---- host -> transmitter --------------------------------------------------------------------------
class MoveTo(_Msg):
    type: Literal["move_to"] = "move_to"
    theta_rad: float


class Sweep(_Msg):
    type: Literal["sweep"] = "sweep"
    omega_rad_s: float
    end_rad: float


class Stop(_Msg):
    type: Literal["stop"] = "stop"


class EStop(_Msg):
    type: Literal["e_stop"] = "e_stop"


class ResetFault(_Msg):
    type: Literal["reset_fault"] = "reset_fault"


class SetIdle(_Msg):
    type: Literal["set_idle"] = "set_idle"


class Laser(_Msg):
    type: Literal["laser"] = "laser"
    on: bool


class SetController(_Msg):
    type: Literal["set_controller"] = "set_controller"
    name: str
    gains: dict[str, float] = Field(default_factory=dict)


class Telemetry(_Msg):
    """Start (on=true) or stop the 500 Hz telemetry stream."""

    type: Literal["telemetry"] = "telemetry"
    on: bool


class SimAdvance(_Msg):
    """Simulator only (lockstep mode): advance the shared world by ``dt_s`` and report. The
    emulator answers with the detector's frames and a ``sim_sync`` on the detector link, then
    the transmitter's frames and the ``ack`` on the transmitter link. Real devices refuse it."""

    type: Literal["sim_advance"] = "sim_advance"
    dt_s: float = Field(ge=0.0, le=60.0)


# ---- transmitter -> host --------------------------------------------------------------------------
class TxStatus(_Msg):
    type: Literal["tx_status"] = "tx_status"
    ack_seq: int | None = None  # the hello / get_status it answers, None if unsolicited
    firmware: str
    mode: Literal["idle", "position", "velocity", "e_stop"]
    laser_on: bool
    theta_rad: float
    theta_ref_rad: float
    controller: str
    fault: str | None = None
    telemetry_on: bool = False
    moving: bool = False
    boot_id: str | None = None  # changes at every power-up: a new value means the device rebooted


class TelemetryBatch(_Msg):
    """Consecutive 500 Hz samples: sample k was taken at t0_us + k * period_us."""

    type: Literal["telemetry_batch"] = "telemetry_batch"
    t0_us: int
    period_us: int = Field(gt=0)
    mode: Literal["idle", "position", "velocity", "e_stop"]
    theta_rad: list[float]
    theta_ref_rad: list[float]
    voltage_v: list[float]
    current_a: list[float]


class Notice(_Msg):
    """The transmitter finished something: a move settled (move_done) or a sweep reached its end."""

    type: Literal["notice"] = "notice"
    kind: Literal["move_done", "sweep_done"]
    t_event_us: int
    theta_rad: float


# ---- detector -> host -----------------------------------------------------------------------------
class DetStatus(_Msg):
    type: Literal["det_status"] = "det_status"
    ack_seq: int | None = None
    firmware: str
    placed: bool
    battery_pct: float
    boot_id: str | None = None  # changes at every power-up: a new value means the device rebooted


class Beam(_Msg):
    """Beam entry (after the minimum dwell) or exit; h/v: the PSD reading at the decision."""

    type: Literal["beam"] = "beam"
    kind: Literal["entry", "exit"]
    t_detector_us: int
    h_mm: float
    v_mm: float


class PsdBatch(_Msg):
    """PSD readings; h/v are null while the spot is off the PSD."""

    type: Literal["psd"] = "psd"
    t_sample_us: list[int]
    h_mm: list[float | None]
    v_mm: list[float | None]


class Battery(_Msg):
    type: Literal["battery"] = "battery"
    pct: float = Field(ge=0.0, le=100.0)


class SimPlace(_Msg):
    """Simulator only (detector link): the simulated operator puts the detector at a floor point.
    Real detectors refuse it."""

    type: Literal["sim_place"] = "sim_place"
    x_mm: float = Field(ge=-1e6, le=1e6)
    y_mm: float = Field(ge=-1e6, le=1e6)
    yaw_rad: float = Field(default=0.0, ge=-1.6, le=1.6)


class SimSync(_Msg):
    """Simulator only: the detector's frames for the last ``sim_advance`` are all sent."""

    type: Literal["sim_sync"] = "sim_sync"


HOST_MESSAGES = (Hello, GetStatus, MoveTo, Sweep, Stop, EStop, ResetFault, SetIdle, Laser, SetController,
                 Telemetry, SimAdvance, SimPlace)
TX_MESSAGES = (Ack, Nak, Fault, TxStatus, TelemetryBatch, Notice)
DET_MESSAGES = (Ack, Nak, Fault, DetStatus, Beam, PsdBatch, Battery, SimSync)

Message = Annotated[
    Ack | Nak | Fault | Hello | GetStatus | MoveTo | Sweep | Stop | EStop | ResetFault | SetIdle | Laser
    | SetController | Telemetry | SimAdvance | SimPlace | TxStatus | TelemetryBatch | Notice | DetStatus | Beam
    | PsdBatch | Battery | SimSync,
    Field(discriminator="type"),
]
MESSAGE_ADAPTER: TypeAdapter = TypeAdapter(Message)

MESSAGE_TYPES: dict[str, type[_Msg]] = {
    cls.model_fields["type"].default: cls for cls in {*HOST_MESSAGES, *TX_MESSAGES, *DET_MESSAGES}
}


def protocol_json_schema() -> dict:
    """JSON Schema of every frame payload (with its ``type``), for other implementations (firmware)."""
    return MESSAGE_ADAPTER.json_schema()
