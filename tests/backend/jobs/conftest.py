"""Job-runner fixtures: a real SQLite file and an executor that runs plan messages on the
simulated world as fast as possible (no wall clock)."""

import pytest

from backend.jobs.sim_executor import SimWorldExecutor
from backend.storage.db import make_engine, make_sessionmaker
from backend.storage.repo import Repo
from sim.firmware import TransmitterTwin
from sim.plant import Plant
from sim.rig import reference_rig
from sim.world import World
from tests.sim.test_world import SimplePD


class WorldExecutor(SimWorldExecutor):
    """Fast in-process executor for runner tests."""


@pytest.fixture
def repo(tmp_path):
    return Repo(make_sessionmaker(make_engine(f"sqlite:///{tmp_path / 'jobs.sqlite'}")))


@pytest.fixture
def world():
    tx = TransmitterTwin(plant=Plant(reference_rig()), controllers={"pd": SimplePD}, controller_name="pd")
    return World(tx)
