"""Service settings (pydantic-settings): environment variables LASERALIGN_*, or CLI flags."""

from __future__ import annotations

from pathlib import Path

from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="LASERALIGN_")

    host: str = "127.0.0.1"  # never 0.0.0.0 by default (STYLE.md)
    port: int = 8000
    viser_port: int = 8080
    device: str = "sim"  # "sim" or a serial URL (issue 5)
    db_url: str = f"sqlite:///{Path('var') / 'laseralign.sqlite'}"
    sim_seed: int = 0
