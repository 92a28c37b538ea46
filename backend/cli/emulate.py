"""``laseralign emulate``: serve the simulated transmitter and detector(s) over real byte streams, from
one shared simulated world, so the service's serial path runs end to end.

    laseralign emulate --pty              prints "transmitter: /dev/pts/N" and "detector: /dev/pts/M"
    laseralign emulate --tcp 7000         transmitter on 127.0.0.1:7000, detector on 127.0.0.1:7001
    laseralign emulate --detectors 3      three detectors: "detector 1: ...", "detector 2: ..." follow;
                                          over TCP detector i listens on PORT+1+i

The last line printed is the device setting for the service: e.g. ``laseralign serve --device
/dev/pts/N,/dev/pts/M`` or ``--device socket://127.0.0.1:7000?detectors=3``.
Real time by default; ``--lockstep`` lets the world advance only on the host's ``sim_advance``
(append ``#lockstep`` to the device setting on the host side). Stop with Ctrl-C or SIGTERM.

Faults for tests and demos, repeatable, T and D in seconds of emulator time (docs/service.md):

    --fault link-drop:at=T,for=D[,device=transmitter|detector]   --fault reboot:at=T
    --fault beam-block:at=T,for=D                                 --fault garble:rate=R
"""

from __future__ import annotations

import os
import signal
import sys


def _parse_xy(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--detector-at wants X_MM,Y_MM, got {text!r}") from None
    return x, y


def _emulate(args) -> int:
    from backend.emulator.core import EmulatorCore
    from backend.emulator.faults import FaultPlan
    from backend.emulator.server import EmulatorServer
    from backend.emulator.worlds import DEFAULT_DETECTOR_AT_MM, default_detector_at_mm, sim_world

    try:
        faults = FaultPlan.parse(args.fault, seed=args.seed)
    except ValueError as exc:
        print(f"laseralign emulate: {exc}", file=sys.stderr)
        return 2
    n = args.detectors
    if not 1 <= n <= 8 or len(args.detector_at) > n:
        print(f"laseralign emulate: --detectors must be 1..8 and at least the number of --detector-at "
              f"({len(args.detector_at)}), got {n}", file=sys.stderr)
        return 2
    try:
        spots = [_parse_xy(t) for t in args.detector_at]
    except ValueError as exc:
        print(f"laseralign emulate: {exc}", file=sys.stderr)
        return 2
    if args.no_detector:
        at = None
    elif spots:  # the ones given, the rest where the default world puts them
        at = spots + [default_detector_at_mm(i) for i in range(len(spots), n)]
    else:
        at = DEFAULT_DETECTOR_AT_MM
    world = sim_world(args.seed, controller=args.controller, detector_at_mm=at, n_detectors=n)
    core = EmulatorCore(world, lockstep=args.lockstep, faults=faults, boot_prefix=os.urandom(3).hex())
    runner = EmulatorServer(core, realtime=not args.lockstep)
    mode = "lockstep" if args.lockstep else "real time"
    if args.tcp is not None:
        urls = {link: f"socket://{args.host}:{port}" for link, port in runner.listen_tcp(args.host, args.tcp).items()}
    else:
        urls = runner.open_ptys()
    for i, link in enumerate(core.links):
        what = "transmitter" if link == "tx" else ("detector" if i == 1 else f"detector {i - 1}")
        print(f"{what}: {urls[link]}", flush=True)
    print(f"device: {','.join(urls[link] for link in core.links)}{'#lockstep' if args.lockstep else ''}", flush=True)
    for fault in faults.faults:
        print(f"fault: {fault}", file=sys.stderr, flush=True)
    print(f"emulating ({mode}, seed {args.seed}); Ctrl-C to stop", file=sys.stderr, flush=True)

    def _stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _stop)
    try:
        runner.serve()
    except KeyboardInterrupt:
        pass
    finally:
        runner.close()
    return 0


def register(sub) -> None:
    p = sub.add_parser("emulate", help="serve the simulated devices on ptys or TCP ports (one per device)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true", help="one pseudo-terminal per device (default); prints the paths")
    where.add_argument("--tcp", type=int, metavar="PORT", help="transmitter on PORT, detector i on PORT+1+i")
    p.add_argument("--detectors", type=int, default=1, metavar="N", help="simulated detectors, 1..8 (default 1)")
    p.add_argument("--host", default="127.0.0.1", help="bind address for --tcp (default 127.0.0.1)")
    p.add_argument("--lockstep", action="store_true", help="advance only on the host's sim_advance")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--controller", default="best", help="the firmware's control law (sim.control name)")
    p.add_argument("--detector-at", action="append", default=[], metavar="X_MM,Y_MM",
                   help="where the operator put the detector (repeat: detector 0, 1, ...; the others stand 10 m "
                        "out, an eighth of a turn apart)")
    p.add_argument("--no-detector", action="store_true", help="no detector placed")
    p.add_argument("--fault", action="append", default=[], metavar="KIND:K=V,...",
                   help="inject a fault (repeatable; T, D in s of emulator time): link-drop:at=T,for=D"
                        "[,device=transmitter|detector|detector1..7], reboot:at=T[,device=...], beam-block:at=T,for=D, "
                        "garble:rate=R")
    p.set_defaults(func=_emulate)
