"""The service container: storage, devices, job runner and live stream, owned by the FastAPI
lifespan and closed in reverse order (STYLE.md pattern 7)."""

from __future__ import annotations

from collections.abc import Callable

from backend.api.stream import Broadcaster
from backend.jobs.runner import JobRunner, PlanFactory
from backend.settings import Settings
from backend.storage.db import make_engine, make_sessionmaker
from backend.storage.repo import Repo


class Service:
    def __init__(self, settings: Settings, devices_factory: Callable, plan_factory: PlanFactory):
        self.settings = settings
        self.devices_factory = devices_factory
        self.plan_factory = plan_factory
        self.broadcaster = Broadcaster()
        self.engine = make_engine(settings.db_url)
        self.repo = Repo(make_sessionmaker(self.engine))
        self.devices: dict = {}
        self.runner: JobRunner | None = None

    async def start(self) -> None:
        self.devices = await self.devices_factory(self.settings, self.broadcaster.publish)
        self.runner = JobRunner(self.repo, self.devices, self.plan_factory, self.broadcaster.publish)
        await self.runner.start()

    async def stop(self) -> None:
        if self.runner is not None:
            await self.runner.stop()
        for dev in reversed(list(self.devices.values())):
            close = getattr(dev, "close", None)
            if close is not None:
                await close()
        self.engine.dispose()

    def world(self):
        """The simulated world behind the default device, or None on real hardware."""
        dev = self.devices.get("default")
        return getattr(dev, "world", None)
