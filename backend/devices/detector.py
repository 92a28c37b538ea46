"""The detector driver: beam entry/exit events, PSD readings, battery and faults, over any Transport.

Besides the link latency of every frame it records the age of each event on arrival at the host,
``event_age:<kind>`` = host receive time - the detector's decision time, and ``psd_age`` for
readings: the detector-to-host latency the service owns now that it replaces the tablet console's
relay (thesis §5.3).

Several detectors (issue 13): one driver per detector link. ``index`` numbers them 0..N-1, ``name``
is the link's frame sender ("det", "det1", ...); every event and reading is tagged with ``index``.
Detector 0 calls itself "detector" in its messages (as with one detector), the others
"detector i (det<i>)", so a lost link or a stall names which detector.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import replace

from api_schema import protocol as p
from api_schema.protocol import detector_name
from backend.devices.link import DeviceDisconnected, DeviceLink, DeviceTimeout
from backend.devices.records import BeamEvent, DetectorStatus, PSDReading
from backend.wire.codec import Frame


class DetectorDriver(DeviceLink):
    device_name = "detector"

    def __init__(self, transport, now, timeout_s: float | None = None, index: int = 0):
        super().__init__(transport, now, **({} if timeout_s is None else {"timeout_s": timeout_s}))
        self.index, self.name = index, detector_name(index)
        if index:
            self.device_name = f"detector {index} ({self.name})"
        self._status = DetectorStatus()
        self._events: list[BeamEvent] = []
        self._readings: list[PSDReading] = []
        self._sync_us = -1
        self._sync_waiting_us: int | None = None
        self._synced = asyncio.Event()
        self.add_listener(self._synced)  # a lost link wakes the lockstep wait at once

    @property
    def status(self) -> DetectorStatus:
        return replace(self._status, connected=self.connected)

    async def connect(self, keep_trying: bool = False) -> DetectorStatus:
        await super().connect(keep_trying=keep_trying)
        return self.status

    @property
    def simulated(self) -> bool:
        """The far end is the emulator (it accepts the simulator-only commands)."""
        return self._status.firmware.startswith("laseralign-emulator")

    async def sim_place(self, x_mm: float, y_mm: float, yaw_rad: float = 0.0) -> None:
        """Simulator only: the simulated operator puts the detector at a floor point."""
        await self.request(p.SimPlace(x_mm=x_mm, y_mm=y_mm, yaw_rad=yaw_rad))

    async def get_status(self) -> DetectorStatus:
        await self.request(p.GetStatus())
        return self.status

    def drain(self) -> tuple[list[BeamEvent], list[PSDReading]]:
        """Beam events and PSD readings received since the last call."""
        ev, rd = self._events, self._readings
        self._events, self._readings = [], []
        return ev, rd

    async def wait_synced(self, t_us: int, timeout_s: float | None = None) -> None:
        """Simulator only (lockstep): wait for the detector's ``sim_sync`` stamped at ``t_us`` or later."""
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        self._sync_waiting_us = t_us
        try:
            while self._sync_us < t_us:
                if not self.connected:
                    raise DeviceDisconnected(f"detector is not connected ({self.lost_reason})")
                self._synced.clear()
                try:
                    await asyncio.wait_for(self._synced.wait(), timeout_s)
                except TimeoutError:
                    if self.state == "connected":
                        self._lose(f"no sim_sync within {timeout_s:g} s")
                    raise DeviceTimeout(f"detector sent no sim_sync for t = {t_us} us within {timeout_s:g} s "
                                        f"(last {self._sync_us} us); link: {self.transport.name}") from None
        finally:
            self._sync_waiting_us = None

    def _on_garbled(self) -> None:
        """Lockstep: the lost frame may have been the sim_sync being waited for; do not wait for it
        (the next advance brings a later one). What else it carried is lost either way."""
        if self._sync_waiting_us is not None:
            self._sync_us = max(self._sync_us, self._sync_waiting_us)
            self._synced.set()

    def _on_message(self, frame: Frame, rx_s: float) -> None:
        msg, st = frame.msg, self._status
        if isinstance(msg, p.DetStatus):
            st.firmware, st.placed, st.battery_pct = msg.firmware, msg.placed, msg.battery_pct
        elif isinstance(msg, p.Beam):
            t_det = self.to_host_s(msg.t_detector_us)
            self._events.append(BeamEvent(msg.kind, None, t_det, self.to_host_s(frame.t_us), msg.h_mm, msg.v_mm,
                                          rx_s, self.index))
            if self.clock_synced:
                self.latency.record(f"event_age:{msg.kind}", rx_s - t_det)
            self._notify()
        elif isinstance(msg, p.PsdBatch):
            t_arr = self.to_host_s(frame.t_us)
            for t_us, h, v in zip(msg.t_sample_us, msg.h_mm, msg.v_mm, strict=True):
                on = h is not None and v is not None
                t_s = self.to_host_s(t_us)
                self._readings.append(PSDReading(t_s, t_arr, h if on else math.nan, v if on else math.nan, on,
                                                 self.index))
                if self.clock_synced:
                    self.latency.record("psd_age", rx_s - t_s)
        elif isinstance(msg, p.Battery):
            st.battery_pct = msg.pct
        elif isinstance(msg, p.Fault):
            st.fault = msg.code
            self._notify()
        elif isinstance(msg, p.SimSync):
            self._sync_us = max(self._sync_us, frame.t_us)
            self._synced.set()
