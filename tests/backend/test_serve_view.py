"""`laseralign serve` starts the viser 3D view in its own process: the view must not outlive the
service, however the service ends. Found in the sixth session: after SIGTERM (uvicorn re-raises the
signal once it has shut down, so serve's own clean-up never ran) the view kept its port, and the
next service's proxied /viser/ answered from the orphan. Real processes, real ports."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import httpx
import pytest

from tests.backend.test_restart import LASERALIGN, ROOT, free_port


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(x) for x in f.read().split()]
    except OSError:
        return []


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.exists("/proc/self/task"), reason="reads the process tree from /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["sigterm", "kill-9"])
def test_the_3d_view_does_not_outlive_the_service(tmp_path, sig):
    port, vport = free_port(), free_port()
    env = {**os.environ, "LASERALIGN_VISER_PORT": str(vport)}
    proc = subprocess.Popen(LASERALIGN + ["serve", "--port", str(port), "--db", f"sqlite:///{tmp_path / 'v.sqlite'}"],
                            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        view = None
        for _ in range(600):
            view = next((c for c in _children(proc.pid) if "frontend.viser_view" in _cmdline(c)), None)
            try:
                if view and httpx.get(f"http://127.0.0.1:{vport}/", timeout=1.0).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert proc.poll() is None, "the service exited at start"
            time.sleep(0.1)
        else:
            pytest.fail("the 3D view did not start")
        proc.send_signal(sig)
        proc.wait(timeout=30)
        for _ in range(100):
            if not _alive(view):
                break
            time.sleep(0.1)
        assert not _alive(view), f"the 3D view {view} outlived the service ({sig.name})"
    finally:
        if proc.poll() is None:
            proc.kill()
        if view and _alive(view):
            os.kill(view, signal.SIGKILL)
