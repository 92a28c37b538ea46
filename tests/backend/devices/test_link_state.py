"""A link's health is consistent while it (re)connects (issue 10 item 3): ``connected`` only once
the hello and the clock sync are done, so no health snapshot shows a link connected in state
"connecting" or "reconnecting" (it did: ``connected`` was set before the hello, and the TCP link
test once caught a degraded snapshot with both links connected). In-process emulator, lockstep."""

import asyncio

from backend.wire.codec import Frame, FrameDecoder
from tests.backend.devices.harness import harness


def watch_commands(link) -> list:
    """Snapshot the link's health at every command it writes (the real transport still sends it)."""
    seen, write = [], link.transport.write

    async def recording_write(data: bytes) -> None:
        types = [item.msg.type for item in FrameDecoder().feed(data) if isinstance(item, Frame)]
        seen.append((types, link.health()))
        await write(data)

    link.transport.write = recording_write
    return seen


async def wait_state(link, state: str, timeout_s: float = 5.0) -> None:
    async def poll():
        while link.state != state:
            await asyncio.sleep(0.01)

    await asyncio.wait_for(poll(), timeout_s)


def test_a_reopening_link_is_not_connected_until_its_hello_is_done():
    asyncio.run(_reopen())


async def _reopen():
    async with harness("inprocess") as h:
        link = h.tx
        assert link.health()["connected"] and link.health()["state"] == "connected"
        seen = watch_commands(link)
        await link.transport.close()  # the cable is pulled: the reader sees the end, the link reconnects
        await wait_state(link, "reconnecting", 1.0)
        assert not link.health()["connected"]
        await wait_state(link, "connected")
        during = [health for types, health in seen if "hello" in types or "get_status" in types]
        assert during, "the reconnect sent no hello"
        assert all(not hh["connected"] and hh["state"] == "reconnecting" for hh in during), during
        assert all(hh["connected"] == (hh["state"] in ("connected", "stalled")) for _, hh in seen)
        assert link.health()["connected"] and link.reconnects == 1
