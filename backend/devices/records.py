"""What the drivers hand their users: received data as plain records, times in host-clock seconds.

Field names match the simulator's records (sim.firmware.TelemetrySample/Notice, sim.optics.BeamEvent/
PSDReading), so plans read the answers of ``world_executor`` and ``DeviceExecutor`` alike. A real
detector does not know when the beam truly crossed its edge: ``BeamEvent.t_true_s`` is None here.
``t_arrival_s`` is the device's send time converted to the host clock, ``t_received_s`` the host's
receive time. ``detector``: which detector sent the event or reading (0..N-1; the link "det" is 0,
"det1" is 1, ...), as the simulator's records carry the world's slot index.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TelemetrySample:
    t_s: float  # host clock (the link's current clock-offset estimate: it may step when re-estimated)
    theta_rad: float
    theta_ref_rad: float
    voltage_v: float
    current_a: float
    mode: str
    t_device_s: float | None = None  # the device's own sample clock: exactly one period apart, no steps


@dataclass(frozen=True)
class Notice:
    """move_done, sweep_done, or fault (detail: the fault code) from the transmitter."""

    kind: str
    t_s: float
    theta_rad: float
    detail: str = ""


@dataclass(frozen=True)
class BeamEvent:
    kind: str
    t_true_s: float | None
    t_detector_s: float
    t_arrival_s: float
    h_mm: float
    v_mm: float
    t_received_s: float = 0.0
    detector: int = 0  # which detector (0..N-1; link "det", "det1", ...) sent it


@dataclass(frozen=True)
class PSDReading:
    t_sample_s: float
    t_arrival_s: float
    h_mm: float
    v_mm: float
    on: bool
    detector: int = 0  # which detector (0..N-1) sent it


@dataclass
class TransmitterStatus:
    connected: bool = False
    firmware: str = ""
    mode: str = "idle"
    laser_on: bool = False
    theta_rad: float = 0.0
    theta_ref_rad: float = 0.0
    controller: str = ""
    fault: str | None = None
    telemetry_on: bool = False
    moving: bool = False


@dataclass
class DetectorStatus:
    connected: bool = False
    firmware: str = ""
    placed: bool = False
    battery_pct: float | None = None
    fault: str | None = None
