"""Measure the links' latency on a running setup: ``python -m backend.factory.latency_probe --device SETTING``.

Connects both drivers, turns telemetry and the laser on, parks the beam on the detector, sweeps
back and forth across it for ``--seconds``, and prints the drivers' latency statistics as JSON
(milliseconds): command round trips (``rtt:*``), per-frame link latency (``link:*``: host receive
time - device send time, with the clock offset from the tightest round trip), and on the detector
the age of events and readings on arrival (``event_age:*``, ``psd_age``: host receive time - the
detector's decision / sample time).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math

from backend.factory import DEFAULT_DETECTOR_AT_MM, open_devices
from backend.plans import messages as m

KEYS = ("rtt:get_status", "rtt:sweep", "link:telemetry_batch", "link:notice", "link:beam", "link:psd",
        "event_age:entry", "event_age:exit", "psd_age")


def _ms(summary: dict) -> dict:
    return {k: (round(v * 1e3, 3) if k.endswith("_s") else v) for k, v in summary.items()}


async def probe(setting: str, seconds: float, bearing_rad: float) -> dict:
    async with open_devices(setting, timeout_s=10.0) as devices:
        tx, det, ex = devices.transmitter, devices.detector, devices.executor()
        await tx.set_telemetry(True)
        await tx.set_laser(True)
        await tx.move_to(bearing_rad - 0.01)
        await ex.execute(m.WaitFor(("move_done",), timeout_s=10.0))
        t_end, direction = devices.clock.now() + seconds, 1.0
        while devices.clock.now() < t_end:
            await tx.get_status()
            await tx.sweep(0.02 * direction, bearing_rad + 0.01 * direction)
            await ex.execute(m.WaitFor(("sweep_done",), timeout_s=10.0))
            direction = -direction
        await tx.set_laser(False)
        await tx.stop()
        stats = {**tx.latency.summaries(), **det.latency.summaries()}
        return {"device": setting, "offset_tx_s": tx.offset_s, "offset_det_s": det.offset_s,
                **{k: _ms(stats[k]) for k in KEYS if k in stats}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="sim", help="device setting (see backend.factory)")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--bearing-rad", type=float, default=math.atan2(DEFAULT_DETECTOR_AT_MM[1],
                                                                        DEFAULT_DETECTOR_AT_MM[0]))
    args = parser.parse_args(argv)
    print(json.dumps(asyncio.run(probe(args.device, args.seconds, args.bearing_rad)), indent=1))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
