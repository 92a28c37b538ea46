"""Job-runner fixtures: a real SQLite file and a fast executor that carries plan messages out on
the simulated world directly (unit tests of the runner; the service itself goes through the
device drivers, see tests/backend/jobs/test_grid_plan.py)."""

import asyncio

import pytest

from backend.jobs.devices import SimulatedOperator
from backend.plans.world_executor import execute
from backend.storage.db import make_engine, make_sessionmaker
from backend.storage.repo import Repo
from sim.firmware import TransmitterTwin
from sim.plant import Plant
from sim.rig import reference_rig
from sim.world import World
from tests.sim.test_world import SimplePD


class WorldExecutor:
    def __init__(self, world: World):
        self.world = world
        self.operator = SimulatedOperator(world)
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
        self.operator.place(x_mm, y_mm, operator, point_index)


@pytest.fixture
def repo(tmp_path):
    return Repo(make_sessionmaker(make_engine(f"sqlite:///{tmp_path / 'jobs.sqlite'}")))


@pytest.fixture
def world():
    tx = TransmitterTwin(plant=Plant(reference_rig()), controllers={"pd": SimplePD}, controller_name="pd")
    return World(tx)
