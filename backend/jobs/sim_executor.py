"""Executor of plan messages directly on an in-process simulated world.

``realtime=False`` runs as fast as possible (tests, unattended batch jobs); ``realtime=True``
paces waits with the event loop's clock so that an operator sees the motion at its real speed.
Pacing lives here, in the runner side, never in sim/.
"""

from __future__ import annotations

import asyncio
import math

import numpy as np

from backend.plans import messages as m
from backend.plans.world_runner import execute
from sim.world import Placement, World


class SimWorldExecutor:
    def __init__(self, world: World, realtime: bool = False, publish=lambda doc: None, chunk_s: float = 0.02):
        self.world = world
        self.realtime = realtime
        self.publish = publish
        self.chunk_s = chunk_s
        self.safe_calls = 0
        self.placements: dict[int, Placement] = {}  # point index -> where the detector really stood

    async def execute(self, msg):
        if isinstance(msg, (m.Wait, m.WaitFor)) and self.realtime:
            return await self._paced(msg)
        await asyncio.sleep(0)  # let the loop serve requests between messages
        answer = execute(self.world, msg)
        self._publish(answer)
        return answer

    async def _paced(self, msg):
        """Advance in chunks, sleeping until each chunk's simulated time is due."""
        loop = asyncio.get_running_loop()
        t_wall0, t_sim0 = loop.time(), self.world.tx.t_s
        total = msg.dt_s if isinstance(msg, m.Wait) else msg.timeout_s
        acc = m.Arrivals(t_s=t_sim0)
        while self.world.tx.t_s - t_sim0 < total - 1e-9:
            step = min(self.chunk_s, total - (self.world.tx.t_s - t_sim0))
            got = execute(self.world, m.Wait(step))
            self._publish(got)
            acc.extend(got)
            if isinstance(msg, m.WaitFor):
                hit = next((x for x in got.notices + got.events if x.kind in msg.kinds), None)
                if hit is not None:
                    acc.matched = hit
                    break
            due = t_wall0 + (self.world.tx.t_s - t_sim0)
            await asyncio.sleep(max(0.0, due - loop.time()))
        return acc

    def _publish(self, answer) -> None:
        if isinstance(answer, m.Arrivals) and answer.telemetry:
            tel = answer.telemetry
            self.publish({"type": "telemetry", "t_s": [s.t_s for s in tel], "theta_rad": [s.theta_rad for s in tel],
                          "theta_ref_rad": [s.theta_ref_rad for s in tel], "voltage_v": [s.voltage_v for s in tel],
                          "current_a": [s.current_a for s in tel]})

    def status(self) -> dict:
        tx, w = self.world.tx, self.world
        return {"kind": "sim", "connected": True, "laser_on": tx.laser_on, "mode": tx.mode,
                "theta_rad": tx.plant.measure().theta_rad, "fault": tx.fault, "controller": tx.controller_name,
                "detector_placed": w.placement is not None, "battery_pct": w.battery_pct, "t_s": tx.t_s}

    async def safe_state(self) -> None:
        self.safe_calls += 1
        if self.world.tx.mode != "e_stop":
            self.world.tx.set_laser(False)
            self.world.tx.stop()

    async def operator_place(self, x_mm: float, y_mm: float, operator, point_index: int) -> None:
        """The simulated operator: puts the detector near the planned point (uniform in a disc)."""
        rng = np.random.default_rng([operator.seed, point_index])
        r = operator.placement_error_mm * math.sqrt(rng.random())
        a = 2 * math.pi * rng.random()
        yaw = operator.yaw_error_rad * (2 * rng.random() - 1)
        placement = Placement(x_mm + r * math.cos(a), y_mm + r * math.sin(a), yaw)
        self.world.place_detector(placement)
        self.placements[point_index] = placement

