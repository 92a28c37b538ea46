"""The service container: storage, devices, job runner and live stream, owned by the FastAPI
lifespan and closed in reverse order (STYLE.md pattern 7)."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from backend.api.stream import Broadcaster
from backend.jobs.runner import JobRunner, PlanFactory
from backend.settings import Settings
from backend.storage.automation import IdempotencyStore, WebhookStore
from backend.storage.db import make_engine, make_sessionmaker
from backend.storage.repo import Repo
from backend.webhooks.dispatcher import WebhookDispatcher

log = logging.getLogger(__name__)
CLOSE_TIMEOUT_S = 1.0  # per device link, when the service stops


class Service:
    def __init__(self, settings: Settings, devices_factory: Callable, plan_factory: PlanFactory,
                 connect_device: Callable | None = None, recheck_factory: PlanFactory | None = None):
        self.settings = settings
        self.devices_factory = devices_factory
        self.connect_device = connect_device
        self.plan_factory = plan_factory
        self.recheck_factory = recheck_factory  # the re-check plan after a device reboot
        self.broadcaster = Broadcaster()
        self.engine = make_engine(settings.db_url)
        sessions = make_sessionmaker(self.engine)
        self.repo = Repo(sessions)
        self.idempotency = IdempotencyStore(sessions)
        self.webhook_store = WebhookStore(sessions)
        self.webhooks = WebhookDispatcher(self.webhook_store, self.repo, self.broadcaster,
                                          retry_delays_s=settings.webhook_retry_delays_s,
                                          timeout_s=settings.webhook_timeout_s)
        self.devices: dict = {}
        self.runner: JobRunner | None = None

    async def start(self) -> None:
        await self.webhooks.start()
        self.devices = await self.devices_factory(self.settings, self.broadcaster.publish)
        self.runner = JobRunner(self.repo, self.devices, self.plan_factory, self.broadcaster.publish,
                                recheck_factory=self.recheck_factory)
        await self.runner.start()
        self._health_task = asyncio.create_task(self._watch_health(), name="health-watch")

    async def _watch_health(self, period_s: float = 0.5) -> None:
        """Publish a ``{"type": "health", …}`` document whenever the health status changes (the
        stream's clients and the webhooks' device.degraded / device.ok see it)."""
        from backend.api.health import health_of

        last = "ok"
        while True:
            await asyncio.sleep(period_s)
            try:
                h = health_of(self, self.settings.device)
            except Exception:  # a device mid-swap: look again next period
                log.debug("health watch", exc_info=True)
                continue
            if h.status != last:
                last = h.status
                self.broadcaster.publish({"type": "health", **h.model_dump(mode="json")})

    async def stop(self) -> None:
        """Running plans clean up to the safe state and their jobs stay resumable (JobRunner.stop),
        then the links close; every step is bounded, so a stop takes seconds in every mode."""
        task = getattr(self, "_health_task", None)
        if task is not None:
            task.cancel()
        if self.runner is not None:
            await self.runner.stop()
        await self.webhooks.stop()
        for name, dev in reversed(list(self.devices.items())):
            close = getattr(dev, "close", None)
            if close is None:
                continue
            task = asyncio.ensure_future(close())
            await asyncio.wait({task}, timeout=CLOSE_TIMEOUT_S)
            if not task.done():
                task.cancel()
                log.warning("device %s did not close within %.1f s", name, CLOSE_TIMEOUT_S)
            elif task.exception() is not None:
                log.warning("device %s: close failed: %r", name, task.exception())
        self.engine.dispose()

    async def connect(self, device: str, name: str = "default") -> None:
        """Replace the device behind ``name`` (sim, or a serial URL): refused while a job uses it.
        The new link is opened before the old one is closed, so a bad URL leaves the old one."""
        from backend.jobs.runner import JobError

        busy = [j.id for j in self.repo.active_jobs() if j.device == name]
        if busy:
            raise JobError(f"device {name!r} is in use by job(s) {busy}: cancel them first")
        new = await self.connect_device(self.settings, self.broadcaster.publish, device)
        old = self.devices.get(name)
        self.devices[name] = new
        self.runner.executors[name] = new
        if old is not None:
            await old.close()

    def world(self):
        """The simulated world behind the default device, or None on real hardware."""
        dev = self.devices.get("default")
        return getattr(dev, "world", None)
