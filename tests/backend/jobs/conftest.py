"""Job-runner fixtures: a real SQLite file and an executor that runs plan messages on the
simulated world as fast as possible (no wall clock)."""

import asyncio
import math

import numpy as np
import pytest

from backend.plans.world_runner import execute
from backend.storage.db import make_engine, make_sessionmaker
from backend.storage.repo import Repo
from sim.firmware import TransmitterTwin
from sim.plant import Plant
from sim.rig import reference_rig
from sim.world import Placement, World
from tests.sim.test_world import SimplePD


class WorldExecutor:
    """Fast in-process executor for runner tests."""

    def __init__(self, world: World):
        self.world = world
        self.safe_calls = 0

    async def execute(self, msg):
        await asyncio.sleep(0)  # let the event loop serve requests between messages
        return execute(self.world, msg)

    async def safe_state(self):
        self.safe_calls += 1
        if self.world.tx.mode != "e_stop":
            self.world.tx.set_laser(False)
            self.world.tx.stop()

    async def operator_place(self, x_mm, y_mm, operator, point_index):
        rng = np.random.default_rng([operator.seed, point_index])
        r = operator.placement_error_mm * math.sqrt(rng.random())
        a = 2 * math.pi * rng.random()
        self.world.place_detector(Placement(x_mm + r * math.cos(a), y_mm + r * math.sin(a)))


@pytest.fixture
def repo(tmp_path):
    return Repo(make_sessionmaker(make_engine(f"sqlite:///{tmp_path / 'jobs.sqlite'}")))


@pytest.fixture
def world():
    tx = TransmitterTwin(plant=Plant(reference_rig()), controllers={"pd": SimplePD}, controller_name="pd")
    return World(tx)
