"""docker-compose.yml is valid (docker compose config, or Debian's docker-compose where the
compose plugin is missing) and wires the API to the emulator over socket://."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _compose_cmd():
    if shutil.which("docker") and subprocess.run(["docker", "compose", "version"], capture_output=True).returncode == 0:
        return ["docker", "compose"]
    if shutil.which("docker-compose"):
        return ["docker-compose"]
    pytest.fail("no compose client: `make test` installs Debian's docker-compose (make compose-deps)")


def test_compose_file_is_valid_and_connects_the_api_to_the_emulator():
    out = subprocess.run(_compose_cmd() + ["-f", str(ROOT / "docker-compose.yml"), "config"], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "socket://emulator:7000" in out.stdout
    assert "127.0.0.1" in out.stdout  # published on the host's loopback only
    assert "emulate" in out.stdout
