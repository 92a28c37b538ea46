"""Service settings (pydantic-settings): environment variables LASERALIGN_*, or CLI flags."""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="LASERALIGN_")

    host: str = "127.0.0.1"  # never 0.0.0.0 by default (STYLE.md)
    port: int = 8000
    viser_port: int = 8080
    device: str = "sim"  # "sim" or a serial URL (issue 5)
    db_url: str = f"sqlite:///{Path('var') / 'laseralign.sqlite'}"
    sim_seed: int = 0
    sim_realtime: bool = True  # the simulated device runs in real time for operation
    sim_surface_kind: str = "mixed"
    sim_surface_size_mm: float = 10000.0
    sim_surface_amplitude_mm: float = 1.0
    sim_tx_x_mm: float = -1500.0  # where the simulated transmitter really stands on the floor
    sim_tx_y_mm: float = -1500.0
    sim_tx_heading_rad: float = 0.0
    webhook_retry_delays_s: list[float] = [1.0, 5.0, 30.0, 120.0, 600.0]  # backoff between delivery attempts
    webhook_timeout_s: float = 5.0
    # the tablet on the network (issue 14 item 5): beyond loopback = `host` is not a loopback address
    tls_cert: str | None = None  # PEM certificate (`laseralign cert create`); HTTPS when set with tls_key
    tls_key: str | None = None
    insecure_lan: bool = False  # allow plain HTTP beyond loopback (a network one trusts)
    session_ttl_s: float = 12 * 3600.0  # a browser session opened by the login link

    sim_floor: Literal["clean", "workshop", "factory"] = "clean"  # floor disturbances (sim/floor.py)
    sim_detectors: int = Field(default=1, ge=1, le=8)  # detectors of the served simulator (links det, det1, ...)

    @property
    def beyond_loopback(self) -> bool:
        """Whether the service is bound beyond loopback (decided by the ``host`` setting, never by
        who connects): then every read needs authentication and plain HTTP needs ``insecure_lan``."""
        return not is_loopback(self.host)

    @property
    def tls(self) -> bool:
        return bool(self.tls_cert and self.tls_key)


def is_loopback(host: str) -> bool:
    """127.0.0.0/8, ::1 and ``localhost`` are loopback; 0.0.0.0, :: and every other address are not."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a host name: it resolves to something on the network
