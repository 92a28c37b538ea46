"""The ONE place where "simulated or real devices" is decided, from the ``device`` setting.

    sim                          the simulator in its own process, real time, over loopback TCP
                                 (backend/factory/sim_process.py: the service's loop only moves bytes;
                                 ``sim_detectors`` detectors)
    sim#inprocess                in-process simulator, real time (on the service's event loop)
    sim#lockstep                 in-process simulator, time advanced by the host (tests, batch work)
    URL_TX,URL_DET               two serial links: device paths (/dev/ttyUSB0, a pty's /dev/pts/N),
                                 socket://host:port, loop:// -- anything serial.serial_for_url opens
    URL_TX,URL_DET0,URL_DET1,... one link per detector after the transmitter's (up to 8 detectors)
    socket://host:PORT           shorthand for socket://host:PORT,socket://host:PORT+1
                                 (``laseralign emulate --tcp PORT`` serves exactly that)
    socket://host:PORT?detectors=N   transmitter on PORT, detector i on PORT+1+i
                                 (``laseralign emulate --tcp PORT --detectors N``)
    ...#lockstep                 the emulator at the other end runs in lockstep (emulate --lockstep)

Everything else in the service sees only ``Devices``: a transmitter driver, the detector drivers
(``detectors[i]`` on link "det" for 0, "det<i>" after) and a clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

from api_schema.protocol import DETECTOR_NAMES, MAX_DETECTORS
from backend.devices.clock import Clock, LockstepClock, RealTimeClock
from backend.devices.detector import DetectorDriver
from backend.devices.executor import DeviceExecutor
from backend.devices.transmitter import TransmitterDriver
from backend.devices.transport import SerialTransport, Transport
from backend.emulator.core import EmulatorCore
from backend.emulator.worlds import sim_world
from backend.factory.inprocess import InProcessEmulator
from backend.factory.sim_process import SimProcess

LOCKSTEP_SUFFIX = "#lockstep"
IN_PROCESS = "sim#inprocess"
DEFAULT_WORLD = "backend.emulator.worlds:sim_world"
FORMS = (f"accepted: 'sim', 'URL_TX,URL_DET' (e.g. '/dev/ttyUSB0,/dev/ttyUSB1'; more detectors: "
         f"'URL_TX,URL_DET0,URL_DET1,...', up to {MAX_DETECTORS}) or 'socket://host:PORT[?detectors=N]', each "
         f"optionally followed by {LOCKSTEP_SUFFIX}; or '{IN_PROCESS}'")


@dataclass(frozen=True)
class DeviceSetting:
    kind: str  # "sim" or "serial"
    lockstep: bool
    urls: tuple[str, ...] | None = None  # serial: the transmitter's link, then one per detector
    on_loop: bool = False  # sim#inprocess: real time, but on the service's event loop

    @property
    def in_process(self) -> bool:
        """sim: simulated in this process (lockstep always is), not in a process of its own."""
        return self.lockstep or self.on_loop

    @property
    def n_detectors(self) -> int | None:
        """Serial: how many detector links the setting names (sim: None, the world decides)."""
        return None if self.urls is None else len(self.urls) - 1


def _socket_shorthand(setting: str, url: str) -> tuple[str, ...]:
    u = urlsplit(url)
    try:
        port = u.port
    except ValueError:
        port = None
    if port is None or not u.hostname:
        raise ValueError(f"device setting {setting!r}: socket:// needs host and port, as in "
                         f"'socket://127.0.0.1:7000'; {FORMS}")
    query = parse_qs(u.query, keep_blank_values=True)
    unknown = set(query) - {"detectors"}
    if unknown or u.path not in ("", "/"):
        raise ValueError(f"device setting {setting!r}: the socket:// shorthand takes only '?detectors=N'; {FORMS}")
    text = query.get("detectors", ["1"])[-1]
    if not text.isdigit() or not 1 <= int(text) <= MAX_DETECTORS:
        raise ValueError(f"device setting {setting!r}: detectors={text!r} must be a whole number 1..{MAX_DETECTORS}")
    base = f"socket://{u.hostname}"
    return (f"{base}:{port}", *(f"{base}:{port + 1 + i}" for i in range(int(text))))


def parse_device_setting(setting: str) -> DeviceSetting:
    text = setting.strip()
    lockstep = text.endswith(LOCKSTEP_SUFFIX)
    if lockstep:
        text = text[: -len(LOCKSTEP_SUFFIX)]
    if text == "sim":
        return DeviceSetting("sim", lockstep)
    if text == IN_PROCESS:
        return DeviceSetting("sim", lockstep, on_loop=True)
    parts = [s.strip() for s in text.split(",")]
    if len(parts) == 1 and parts[0].startswith("socket://"):
        return DeviceSetting("serial", lockstep, _socket_shorthand(setting, parts[0]))
    if len(parts) > 1 + MAX_DETECTORS:
        raise ValueError(f"device setting {setting!r}: {len(parts)} links, at most 1 + {MAX_DETECTORS} "
                         f"(the transmitter's and one per detector); {FORMS}")
    if len(parts) >= 2 and all(parts):
        return DeviceSetting("serial", lockstep, tuple(parts))
    if len(parts) >= 2:
        raise ValueError(f"device setting {setting!r}: link {parts.index('') + 1} is empty; {FORMS}")
    raise ValueError(f"device setting {setting!r}: two links are needed, one per device; {FORMS}")


@dataclass
class Devices:
    transmitter: TransmitterDriver
    detectors: list[DetectorDriver]
    clock: Clock
    description: str
    emulator: InProcessEmulator | SimProcess | None = None

    @property
    def world(self):
        """The simulated world (a WorldProxy when it runs in its own process); None on hardware."""
        return getattr(self.emulator, "world", None)

    def __post_init__(self) -> None:
        if isinstance(self.detectors, DetectorDriver):  # Devices(tx, det, clock, ...) as with one detector
            self.detectors = [self.detectors]
        if not self.detectors:
            raise ValueError("Devices needs at least one detector driver")

    @property
    def detector(self) -> DetectorDriver:
        """Detector 0 (the only one in a one-detector setup)."""
        return self.detectors[0]

    @property
    def drivers(self) -> list:
        return [self.transmitter, *self.detectors]

    async def connect(self, keep_trying: bool = False) -> None:
        """Connect every link. ``keep_trying``: a device that is not there does not raise; its link
        keeps reconnecting in the background (with backoff) and reports itself as reconnecting."""
        try:
            if isinstance(self.emulator, SimProcess):
                await self.emulator.start()  # spawn the simulator process, wait for its ports
            elif self.emulator is not None:
                self.emulator.start()
            for driver in self.drivers:
                await driver.connect(keep_trying=keep_trying)
            if isinstance(self.clock, LockstepClock) and all(d.connected for d in self.drivers):
                await self.clock.sync()  # the emulator may have run before this session
        except Exception:
            await self.close()
            raise

    async def close(self) -> None:
        for driver in reversed(self.drivers):
            await driver.close()
        if self.emulator is not None:
            await self.emulator.close()

    def executor(self, chunk_s: float = 0.01) -> DeviceExecutor:
        return DeviceExecutor(self.transmitter, self.detectors, self.clock, chunk_s=chunk_s)

    async def __aenter__(self) -> Devices:
        await self.connect()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()


def build_devices(setting: str, clock: Clock, tx_transport: Transport, det_transports: list[Transport], *,
                  timeout_s: float | None = None, emulator: InProcessEmulator | SimProcess | None = None) -> Devices:
    """The drivers over given transports (detector i on ``det_transports[i]``), the lockstep clock
    attached to all of them."""
    tx = TransmitterDriver(tx_transport, clock.now, timeout_s)
    dets = [DetectorDriver(t, clock.now, timeout_s, index=i) for i, t in enumerate(det_transports)]
    if isinstance(clock, LockstepClock):
        clock.attach(tx, *dets)
    return Devices(tx, dets, clock, setting, emulator)


def open_devices(setting: str, *, world=None, seed: int = 0, timeout_s: float | None = None,
                 baudrate: int = 115200, sim_detectors: int = 1,
                 world_builder: tuple[str, dict] | None = None) -> Devices:
    """Build (not yet connect) the drivers for ``setting``. "sim" only: ``world`` (in process; its
    detector slots decide how many detectors there are), else the default world with
    ``sim_detectors`` detectors; ``world_builder`` ("module:function", kwargs) builds it in the
    simulator's own process (plain "sim"), which then has ``sim_detectors`` detectors too."""
    cfg = parse_device_setting(setting)
    clock = LockstepClock() if cfg.lockstep else RealTimeClock()
    if cfg.kind == "sim" and not cfg.in_process:
        if world is not None:
            raise ValueError(f"device setting {setting!r}: a world object is simulated in this process only: "
                             f"use {IN_PROCESS!r} or {LOCKSTEP_SUFFIX!r}, or pass world_builder")
        builder = world_builder or (DEFAULT_WORLD, {"seed": seed, "n_detectors": sim_detectors})
        emulator = SimProcess(*builder, links=("tx", *DETECTOR_NAMES[:sim_detectors]))
        transports = [emulator.transports[link] for link in emulator.links]
        return build_devices(setting, clock, transports[0], transports[1:], timeout_s=timeout_s, emulator=emulator)
    if cfg.kind == "sim":
        world = world if world is not None else sim_world(seed, n_detectors=sim_detectors)
        emulator = InProcessEmulator(EmulatorCore(world, lockstep=cfg.lockstep))
        transports = [emulator.transports[link] for link in emulator.core.links]
        return build_devices(setting, clock, transports[0], transports[1:], timeout_s=timeout_s, emulator=emulator)
    transports = [SerialTransport(url, baudrate=baudrate) for url in cfg.urls]
    return build_devices(setting, clock, transports[0], transports[1:], timeout_s=timeout_s)
