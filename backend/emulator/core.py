"""The device emulator's core: the devices' firmware, as the host sees them over their links,
on one shared simulated world (sim.world). Bytes in, bytes out, time passed in: no I/O, no clock.

Links (``core.links``): ``"tx"`` (the transmitter) and one per detector of the world, ``"det"``
for detector 0 and ``"det1"``, ``"det2"``, ... after it (api_schema.protocol.detector_name); each
detector's frames carry its link name as their sender. ``feed(link, data)`` takes the host's bytes
for one link and returns the devices' answers per link; ``advance(dt_s)`` moves the world on and
returns what the devices send meanwhile. Runners move the bytes (backend/emulator/server.py: ptys,
TCP; the factory: in-process) and decide how time advances:

* lockstep: the world advances only on the host's ``sim_advance`` command, so a run is
  deterministic and as fast as the simulation; partial telemetry batches are flushed at the end
  of each advance, and every detector link gets a ``sim_sync`` after its frames.
* real time: the runner calls ``advance`` with the wall-clock time elapsed; ``sim_advance`` is
  refused.

Device timestamps are the world's clock: the transmitter stamps a frame with the control period
it is sent in; the detector stamps beam and PSD frames with the time they reach the link
(sim.optics' ``t_arrival_s``: detection plus radio latency), and payloads carry the detector's
decision/sample times.

Faults (``faults``: a FaultPlan, ``laseralign emulate --fault``): while a link is down the core
takes no bytes from it and sends none on it, as a cut cable; a reboot resets that device's firmware
state, sequence numbers and decoder, keeps its link silent for REBOOT_S, then announces the new
session with an unsolicited status carrying the new ``boot_id``; a beam block keeps light off the
PSD; garbling flips a bit in a share of the frames sent. Fault edges split ``advance`` so they
take effect at their exact emulator time (to the 2 ms period).
"""

from __future__ import annotations

from api_schema import protocol as p
from api_schema.protocol import DETECTOR_NAMES, detector_index
from backend.emulator.faults import FaultPlan
from backend.wire.codec import Frame, FrameDecoder, FrameFault, SequenceCounter, encode_frame
from sim.firmware import FirmwareError
from sim.world import Placement, World

FIRMWARE = "laseralign-emulator 0.1"
PERIOD_S = 0.002
_NAK_KINDS = ("bad_payload", "unknown_type", "bad_version")
_SILENT_KINDS = ("noise", "sequence_gap", "out_of_order")


def us(t_s: float) -> int:
    return int(round(t_s * 1e6))


class EmulatorCore:
    def __init__(self, world: World, *, lockstep: bool, telemetry_batch: int = p.TELEMETRY_BATCH,
                 battery_period_s: float = 1.0, battery_low_pct: float = 10.0, faults: FaultPlan | None = None,
                 boot_prefix: str = "emu"):
        self.world, self.lockstep = world, lockstep
        self.faults = faults or FaultPlan()
        self.boot_prefix = boot_prefix
        self.links = ("tx", *DETECTOR_NAMES[:world.n_detectors])
        self._boots = {link: 1 for link in self.links}
        self._announce: dict[str, bool] = {}  # links whose device rebooted and has not yet announced it
        self._power_on_controller = world.tx.controller_name
        self.telemetry_batch, self.battery_period_s, self.battery_low_pct = (telemetry_batch, battery_period_s,
                                                                             battery_low_pct)
        self._decoders = {link: FrameDecoder() for link in self.links}
        self._seq = {link: SequenceCounter() for link in self.links}
        self._out = {link: bytearray() for link in self.links}
        self._pending_tel: list = []
        self._next_battery_s = 0.0
        self._battery_low_sent: set[str] = set()

    @property
    def detector_links(self) -> tuple[str, ...]:
        return self.links[1:]

    @property
    def t_s(self) -> float:
        return self.world.tx.t_s

    # ---- bytes in / bytes out -------------------------------------------------------------------
    def feed(self, link: str, data: bytes) -> dict[str, bytes]:
        """Handle the host's bytes on ``link``; returns the bytes each link sends back."""
        if self.faults and self.faults.link_down(link, self.t_s):
            return self._take()  # the link is cut: the bytes are lost
        for item in self._decoders[link].feed(data):
            if isinstance(item, Frame) and isinstance(item.msg, p.Hello):
                self._decoders[link].reset_sequence("host")  # a new host session numbers from 0
            if isinstance(item, FrameFault):
                self._on_bad_frame(link, item)
            elif link == "tx":
                self._on_tx_command(item)
            else:
                self._on_det_command(link, item)
        return self._take()

    def advance(self, dt_s: float) -> dict[str, bytes]:
        """Move the world on by ``dt_s`` (whole 2 ms periods); returns what the devices send."""
        self._advance(dt_s)
        return self._take()

    def _take(self) -> dict[str, bytes]:
        out = {link: bytes(buf) for link, buf in self._out.items()}
        for buf in self._out.values():
            buf.clear()
        return out

    def _send(self, link: str, msg: p._Msg, t_us: int | None = None) -> None:
        if self.faults and self.faults.link_down(link, self.t_s):
            return  # nothing leaves a cut link or a rebooting device
        frame = encode_frame(msg, self._seq[link].take(), us(self.t_s) if t_us is None else t_us, link)
        self._out[link] += self.faults.garble(frame) if self.faults else frame

    def boot_id(self, link: str) -> str:
        return f"{self.boot_prefix}-{link}-{self._boots[link]}"

    def link_down(self, link: str) -> bool:
        """The link is cut now (the server closes a TCP client and refuses new ones meanwhile)."""
        return bool(self.faults) and self.faults.link_down(link, self.t_s)

    def needs_time(self) -> bool:
        """A fault is under way that only the passing of time ends (lockstep: the server advances)."""
        return bool(self.faults) and (self.faults.any_link_down(self.t_s) or bool(self._announce))

    # ---- faults -----------------------------------------------------------------------------------
    def _apply_faults(self) -> None:
        self.world.beam_blocked = self.faults.beam_blocked(self.t_s)
        for link in self.faults.reboots_due(self.t_s):
            self._reboot(link)
        for link in list(self._announce):
            if not self.faults.link_down(link, self.t_s):
                del self._announce[link]
                self._send(link, self._tx_status(None) if link == "tx" else self._det_status(link, None))

    def _reboot(self, link: str) -> None:
        """The device on ``link`` power-cycles: RAM state, numbering and partial input are gone."""
        self._boots[link] += 1
        self._seq[link], self._decoders[link] = SequenceCounter(), FrameDecoder()
        self._out[link].clear()
        if link == "tx":
            self.world.tx.reboot(self._power_on_controller)
            self._pending_tel = []
        self._announce[link] = True

    # ---- commands ---------------------------------------------------------------------------------
    def _on_bad_frame(self, link: str, fault: FrameFault) -> None:
        if fault.kind in _SILENT_KINDS:
            return
        if fault.kind in _NAK_KINDS and fault.seq is not None:
            self._send(link, p.Nak(ack_seq=fault.seq, error=str(fault)))
        else:
            self._send(link, p.Fault(code="bad_frame", detail=str(fault), t_event_us=us(self.t_s)))

    def _tx_status(self, ack_seq: int | None) -> p.TxStatus:
        tx = self.world.tx
        return p.TxStatus(ack_seq=ack_seq, firmware=FIRMWARE, mode=tx.mode, laser_on=tx.laser_on,
                          theta_rad=tx.theta_rad, theta_ref_rad=tx.theta_ref_rad, controller=tx.controller_name,
                          fault=tx.fault, telemetry_on=tx.telemetry_on, moving=tx.moving, boot_id=self.boot_id("tx"))

    def _det_status(self, link: str, ack_seq: int | None) -> p.DetStatus:
        placed = self.world.detectors[detector_index(link)].placement is not None
        return p.DetStatus(ack_seq=ack_seq, firmware=FIRMWARE, placed=placed, battery_pct=self.world.battery_pct,
                           boot_id=self.boot_id(link))

    def _on_tx_command(self, frame: Frame) -> None:
        tx, msg = self.world.tx, frame.msg
        if isinstance(msg, p.Hello | p.GetStatus):
            self._send("tx", self._tx_status(frame.seq))
            return
        actions = {
            p.MoveTo: lambda: tx.move_to(msg.theta_rad),
            p.Sweep: lambda: tx.sweep(msg.omega_rad_s, msg.end_rad),
            p.Stop: tx.stop,
            p.EStop: tx.e_stop,
            p.ResetFault: tx.reset_fault,
            p.SetIdle: tx.set_idle,
            p.Laser: lambda: tx.set_laser(msg.on),
            p.SetController: lambda: tx.set_controller(msg.name, **msg.gains),
            p.Telemetry: lambda: setattr(tx, "telemetry_on", msg.on),
        }
        if isinstance(msg, p.SimAdvance):
            if not self.lockstep:
                self._send("tx", p.Nak(ack_seq=frame.seq, error="sim_advance: the emulator runs in real time"))
                return
            self._advance(msg.dt_s)
            for link in self.detector_links:
                self._send(link, p.SimSync())
            self._send("tx", p.Ack(ack_seq=frame.seq))
            return
        action = actions.get(type(msg))
        if action is None:
            self._send("tx", p.Nak(ack_seq=frame.seq, error=f"the transmitter does not accept {msg.type}"))
            return
        try:
            action()
        except (FirmwareError, TypeError) as exc:
            self._send("tx", p.Nak(ack_seq=frame.seq, error=str(exc)))
            return
        self._send("tx", p.Ack(ack_seq=frame.seq))  # an e_stop's fault notice goes out with the next period

    def _on_det_command(self, link: str, frame: Frame) -> None:
        if isinstance(frame.msg, p.Hello | p.GetStatus):
            self._send(link, self._det_status(link, frame.seq))
        elif isinstance(frame.msg, p.SimPlace):
            try:
                self.world.place_detector(Placement(frame.msg.x_mm, frame.msg.y_mm, frame.msg.yaw_rad),
                                          index=detector_index(link))
            except ValueError as exc:
                self._send(link, p.Nak(ack_seq=frame.seq, error=f"sim_place: {exc}"))
                return
            self._send(link, p.Ack(ack_seq=frame.seq))
        else:
            self._send(link, p.Nak(ack_seq=frame.seq, error=f"the detector does not accept {frame.msg.type}"))

    # ---- time ------------------------------------------------------------------------------------
    def _advance(self, dt_s: float) -> None:
        if not self.faults:
            self._advance_periods(dt_s)
            return
        n_total, t0, done = int(round(dt_s / PERIOD_S)), self.t_s, 0
        self._apply_faults()
        for edge in self.faults.boundaries(t0, t0 + n_total * PERIOD_S) + [t0 + n_total * PERIOD_S]:
            k = min(n_total, max(done, int(-(-(edge - t0 - 1e-9) // PERIOD_S))))
            if k > done:
                self._advance_periods((k - done) * PERIOD_S)
                done = k
            self._apply_faults()

    def _advance_periods(self, dt_s: float) -> None:
        out = self.world.advance(dt_s)
        frames: list[tuple[int, p._Msg]] = []  # transmitter frames, sent in time order
        for s in out.telemetry:
            if self._pending_tel and (s.mode != self._pending_tel[-1].mode):
                frames.append(self._telemetry_frame())
            self._pending_tel.append(s)
            if len(self._pending_tel) >= self.telemetry_batch:
                frames.append(self._telemetry_frame())
        if self._pending_tel and (self.lockstep or not self.world.tx.telemetry_on):
            frames.append(self._telemetry_frame())
        frames += [self._notice_frame(n) for n in out.notices]
        for t_us, msg in sorted(frames, key=lambda f: f[0]):
            self._send("tx", msg, t_us)
        for e in out.events:
            self._send(DETECTOR_NAMES[e.detector],
                       p.Beam(kind=e.kind, t_detector_us=us(e.t_detector_s), h_mm=e.h_mm, v_mm=e.v_mm),
                       us(e.t_arrival_s))
        for i, link in enumerate(self.detector_links):
            r = [x for x in out.readings if x.detector == i]
            if r:
                self._send(link, p.PsdBatch(t_sample_us=[us(x.t_sample_s) for x in r],
                                            h_mm=[x.h_mm if x.on else None for x in r],
                                            v_mm=[x.v_mm if x.on else None for x in r]), us(r[-1].t_arrival_s))
        self._battery()

    def _telemetry_frame(self) -> tuple[int, p.TelemetryBatch]:
        b, self._pending_tel = self._pending_tel, []
        msg = p.TelemetryBatch(t0_us=us(b[0].t_s), period_us=2000, mode=b[0].mode,
                               theta_rad=[s.theta_rad for s in b], theta_ref_rad=[s.theta_ref_rad for s in b],
                               voltage_v=[s.voltage_v for s in b], current_a=[s.current_a for s in b])
        return us(b[-1].t_s), msg

    @staticmethod
    def _notice_frame(n) -> tuple[int, p._Msg]:
        if n.kind == "fault":
            return us(n.t_s), p.Fault(code=n.detail or "fault", detail=n.detail, t_event_us=us(n.t_s),
                                      theta_rad=n.theta_rad)
        return us(n.t_s), p.Notice(kind=n.kind, t_event_us=us(n.t_s), theta_rad=n.theta_rad)

    def _battery(self) -> None:
        pct = self.world.battery_pct
        if self.t_s + 1e-9 >= self._next_battery_s:
            self._next_battery_s = self.t_s + self.battery_period_s
            for link in self.detector_links:
                self._send(link, p.Battery(pct=pct))
        if pct < self.battery_low_pct:
            for link in self.detector_links:
                if link not in self._battery_low_sent:
                    self._battery_low_sent.add(link)
                    self._send(link, p.Fault(code="battery_low", detail=f"battery at {pct:.0f} %",
                                             t_event_us=us(self.t_s)))
