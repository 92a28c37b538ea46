"""Service settings (pydantic-settings): environment variables LASERALIGN_*, or CLI flags."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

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
    sim_floor: Literal["clean", "workshop", "factory"] = "clean"  # floor disturbances (sim/floor.py)
