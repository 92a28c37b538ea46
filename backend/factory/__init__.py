"""Above both sides of the link: the ONE place where the device setting picks simulated or serial
devices (``open_devices``), and the in-process simulator that wires the device side (backend.emulator)
to the host-side drivers (backend.devices) through in-memory transports.

    devices        parse_device_setting, open_devices, build_devices, Devices (drivers and a clock)
    inprocess      InProcessEmulator: an EmulatorCore behind InProcessTransports
    latency_probe  ``python -m backend.factory.latency_probe --device SETTING``

Layers (import-linter contracts in pyproject.toml, docs/protocol.md "Code layout"):

    backend.factory                      (picks, builds, wires)
    backend.devices | backend.emulator   (host-side drivers | device side; neither imports the other)
    backend.wire                         (the frame codec both sides speak)
"""

from backend.emulator.worlds import DEFAULT_DETECTOR_AT_MM, sim_world
from backend.factory.devices import (
    LOCKSTEP_SUFFIX,
    Devices,
    DeviceSetting,
    build_devices,
    open_devices,
    parse_device_setting,
)

__all__ = ["DEFAULT_DETECTOR_AT_MM", "LOCKSTEP_SUFFIX", "DeviceSetting", "Devices", "build_devices", "open_devices",
           "parse_device_setting", "sim_world"]
