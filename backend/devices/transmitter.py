"""The transmitter driver: motor, encoder, current sensor and laser, over any Transport.

Every command waits for its ack (or raises DeviceRefused with the firmware's reason, DeviceTimeout,
DeviceDisconnected). Telemetry and notices queue up until ``drain()``; ``status`` follows acks,
status answers, telemetry and faults.
"""

from __future__ import annotations

from dataclasses import replace

from api_schema import protocol as p
from backend.devices.link import DeviceLink
from backend.devices.records import Notice, TelemetrySample, TransmitterStatus
from backend.wire.codec import Frame


class TransmitterDriver(DeviceLink):
    device_name = "transmitter"

    def __init__(self, transport, now, timeout_s: float | None = None):
        super().__init__(transport, now, **({} if timeout_s is None else {"timeout_s": timeout_s}))
        self._status = TransmitterStatus()
        self._telemetry: list[TelemetrySample] = []
        self._notices: list[Notice] = []
        self.telemetry_wanted = False  # re-applied on every new session (a rebooted device starts with it off)
        self.controller_setting: tuple[str, dict] | None = None  # the last set_controller (restored after a reboot)

    @property
    def status(self) -> TransmitterStatus:
        return replace(self._status, connected=self.connected)

    # ---- commands ----------------------------------------------------------------------------------
    async def connect(self, keep_trying: bool = False) -> TransmitterStatus:
        await super().connect(keep_trying=keep_trying)
        return self.status

    async def get_status(self) -> TransmitterStatus:
        await self.request(p.GetStatus())
        return self.status

    async def move_to(self, theta_rad: float) -> None:
        await self.request(p.MoveTo(theta_rad=theta_rad))
        self._status.moving, self._status.mode, self._status.theta_ref_rad = True, "position", float(theta_rad)

    async def sweep(self, omega_rad_s: float, end_rad: float) -> None:
        await self.request(p.Sweep(omega_rad_s=omega_rad_s, end_rad=end_rad))
        self._status.moving, self._status.mode = True, "velocity"
        self._status.theta_ref_rad = float(end_rad)

    async def stop(self) -> None:
        await self.request(p.Stop())
        self._status.mode, self._status.moving = "position", True

    async def e_stop(self) -> None:
        await self.request(p.EStop())
        self._status.mode, self._status.laser_on, self._status.fault = "e_stop", False, "e_stop"

    async def reset_fault(self) -> None:
        await self.request(p.ResetFault())
        self._status.fault = None
        if self._status.mode == "e_stop":
            self._status.mode = "idle"

    async def set_idle(self) -> None:
        await self.request(p.SetIdle())
        self._status.mode, self._status.moving = "idle", False

    async def set_laser(self, on: bool) -> None:
        await self.request(p.Laser(on=on))
        self._status.laser_on = bool(on)

    async def set_controller(self, name: str, **gains: float) -> None:
        await self.request(p.SetController(name=name, gains=gains))
        self._status.controller = name
        self.controller_setting = (name, dict(gains))

    async def set_telemetry(self, on: bool) -> None:
        self.telemetry_wanted = bool(on)
        await self.request(p.Telemetry(on=on))
        self._status.telemetry_on = bool(on)

    async def _after_connect(self) -> None:
        if self.telemetry_wanted and not self._status.telemetry_on:
            await self.request(p.Telemetry(on=True))
            self._status.telemetry_on = True

    async def sim_advance(self, dt_s: float) -> float:
        """Simulator only (lockstep): advance the shared world; returns the device time after it."""
        frame = await self.request(p.SimAdvance(dt_s=dt_s))
        return frame.t_us / 1e6

    def _heartbeat(self, msg) -> bool:
        return isinstance(msg, p.TelemetryBatch)

    # ---- received data -----------------------------------------------------------------------------
    def drain(self) -> tuple[list[TelemetrySample], list[Notice]]:
        """Telemetry samples and notices received since the last call."""
        tel, nots = self._telemetry, self._notices
        self._telemetry, self._notices = [], []
        return tel, nots

    def _on_message(self, frame: Frame, rx_s: float) -> None:
        msg, st = frame.msg, self._status
        if isinstance(msg, p.TxStatus):
            for name in ("firmware", "mode", "laser_on", "theta_rad", "theta_ref_rad", "controller", "fault",
                         "telemetry_on", "moving"):
                setattr(st, name, getattr(msg, name))
        elif isinstance(msg, p.TelemetryBatch):
            t0, t0_device_s = self.to_host_s(msg.t0_us), msg.t0_us / 1e6
            self._telemetry += [
                TelemetrySample(t0 + k * msg.period_us / 1e6, th, ref, v, i, msg.mode,
                                t0_device_s + k * msg.period_us / 1e6)
                for k, (th, ref, v, i) in enumerate(zip(msg.theta_rad, msg.theta_ref_rad, msg.voltage_v,
                                                        msg.current_a, strict=True))]
            if msg.theta_rad:
                st.theta_rad, st.theta_ref_rad, st.mode = msg.theta_rad[-1], msg.theta_ref_rad[-1], msg.mode
        elif isinstance(msg, p.Notice):
            st.moving = False
            st.theta_rad = msg.theta_rad
            self._notices.append(Notice(msg.kind, self.to_host_s(msg.t_event_us), msg.theta_rad))
            self._notify()
        elif isinstance(msg, p.Fault):
            st.fault = msg.code
            if msg.code == "e_stop":
                st.mode, st.laser_on, st.moving = "e_stop", False, False
            theta = st.theta_rad if msg.theta_rad is None else msg.theta_rad
            self._notices.append(Notice("fault", self.to_host_s(msg.t_event_us), theta, msg.code))
            self._notify()
