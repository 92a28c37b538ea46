"""The ONE place where "simulated or real devices" is decided, from the ``device`` setting.

    sim                          in-process simulator, real time
    sim#lockstep                 in-process simulator, time advanced by the host (tests, batch work)
    URL_TX,URL_DET               two serial links: device paths (/dev/ttyUSB0, a pty's /dev/pts/N),
                                 socket://host:port, loop:// -- anything serial.serial_for_url opens
    socket://host:PORT           shorthand for socket://host:PORT,socket://host:PORT+1
                                 (``laseralign emulate --tcp PORT`` serves exactly that)
    ...#lockstep                 the emulator at the other end runs in lockstep (emulate --lockstep)

Everything else in the service sees only ``Devices``: two drivers and a clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from urllib.parse import urlsplit

from backend.devices.clock import Clock, LockstepClock, RealTimeClock
from backend.devices.detector import DetectorDriver
from backend.devices.executor import DeviceExecutor
from backend.devices.transmitter import TransmitterDriver
from backend.devices.transport import SerialTransport
from backend.emulator.core import EmulatorCore
from backend.emulator.worlds import sim_world
from backend.factory.inprocess import InProcessEmulator

LOCKSTEP_SUFFIX = "#lockstep"
FORMS = (f"accepted: 'sim', 'URL_TX,URL_DET' (e.g. '/dev/ttyUSB0,/dev/ttyUSB1') or 'socket://host:PORT', "
         f"each optionally followed by {LOCKSTEP_SUFFIX}")


@dataclass(frozen=True)
class DeviceSetting:
    kind: str  # "sim" or "serial"
    lockstep: bool
    urls: tuple[str, str] | None = None


def parse_device_setting(setting: str) -> DeviceSetting:
    text = setting.strip()
    lockstep = text.endswith(LOCKSTEP_SUFFIX)
    if lockstep:
        text = text[: -len(LOCKSTEP_SUFFIX)]
    if text == "sim":
        return DeviceSetting("sim", lockstep)
    parts = [s.strip() for s in text.split(",")]
    if len(parts) == 2 and all(parts):
        return DeviceSetting("serial", lockstep, (parts[0], parts[1]))
    if len(parts) == 1 and parts[0].startswith("socket://"):
        u = urlsplit(parts[0])
        try:
            port = u.port
        except ValueError:
            port = None
        if port is None or not u.hostname:
            raise ValueError(f"device setting {setting!r}: socket:// needs host and port, as in "
                             f"'socket://127.0.0.1:7000'; {FORMS}")
        return DeviceSetting("serial", lockstep, (parts[0], f"socket://{u.hostname}:{u.port + 1}"))
    raise ValueError(f"device setting {setting!r}: two links are needed, one per device; {FORMS}")


@dataclass
class Devices:
    transmitter: TransmitterDriver
    detector: DetectorDriver
    clock: Clock
    description: str
    emulator: InProcessEmulator | None = None

    async def connect(self, keep_trying: bool = False) -> None:
        """Connect both links. ``keep_trying``: a device that is not there does not raise; its link
        keeps reconnecting in the background (with backoff) and reports itself as reconnecting."""
        if self.emulator is not None:
            self.emulator.start()
        try:
            await self.transmitter.connect(keep_trying=keep_trying)
            await self.detector.connect(keep_trying=keep_trying)
            if isinstance(self.clock, LockstepClock) and self.transmitter.connected and self.detector.connected:
                await self.clock.sync()  # the emulator may have run before this session
        except Exception:
            await self.close()
            raise

    async def close(self) -> None:
        await self.detector.close()
        await self.transmitter.close()
        if self.emulator is not None:
            await self.emulator.close()

    def executor(self, chunk_s: float = 0.01) -> DeviceExecutor:
        return DeviceExecutor(self.transmitter, self.detector, self.clock, chunk_s=chunk_s)

    async def __aenter__(self) -> Devices:
        await self.connect()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()


def open_devices(setting: str, *, world=None, seed: int = 0, timeout_s: float | None = None,
                 baudrate: int = 115200) -> Devices:
    """Build (not yet connect) both drivers for ``setting``; ``world`` is used by "sim" only."""
    cfg = parse_device_setting(setting)
    clock = LockstepClock() if cfg.lockstep else RealTimeClock()
    emulator = None
    if cfg.kind == "sim":
        core = EmulatorCore(world if world is not None else sim_world(seed), lockstep=cfg.lockstep)
        emulator = InProcessEmulator(core)
        tx_transport, det_transport = emulator.transports["tx"], emulator.transports["det"]
    else:
        tx_transport = SerialTransport(cfg.urls[0], baudrate=baudrate)
        det_transport = SerialTransport(cfg.urls[1], baudrate=baudrate)
    tx = TransmitterDriver(tx_transport, clock.now, timeout_s)
    det = DetectorDriver(det_transport, clock.now, timeout_s)
    if isinstance(clock, LockstepClock):
        clock.attach(tx, det)
    return Devices(tx, det, clock, setting, emulator)
