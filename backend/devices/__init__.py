"""The host side of the device link: one driver per device kind (transmitter, detector) over a
Transport, speaking the framed wire protocol of api_schema.protocol (docs/protocol.md) through the
codec in backend.wire. Never imports the device side (backend.emulator) nor the simulator (sim).

    transport     SerialTransport (pyserial URLs, ptys, sockets) and InProcessTransport
    link          what both drivers share: seq/ack matching, timeouts, clock offset, latency stats
    transmitter   TransmitterDriver          detector   DetectorDriver
    clock         RealTimeClock, LockstepClock (simulator only)
    executor      DeviceExecutor: executes plan messages over the drivers (plans.world_executor
                  executes the same messages on the simulated world directly)

The factory that picks sim or serial and builds these is above both sides: backend.factory.
"""
