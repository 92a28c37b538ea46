"""The device layer: one driver per device kind (transmitter, detector) over a Transport, speaking
the framed wire protocol of api_schema.protocol (docs/protocol.md).

    codec         pure frame encoding / streaming decoding with named faults
    transport     SerialTransport (pyserial URLs, ptys, sockets) and InProcessTransport
    link          what both drivers share: seq/ack matching, timeouts, clock offset, latency stats
    transmitter   TransmitterDriver          detector   DetectorDriver
    clock         RealTimeClock, LockstepClock (simulator only)
    executor      DeviceExecutor: runs plan messages over the drivers (as plans.world_runner does on the world)
    emulator      EmulatorCore: both devices' firmware on one simulated world, bytes in / bytes out
    inprocess     the in-process simulator (EmulatorCore behind InProcessTransports)
    runner        EmulatorRunner: the emulator on two ptys or TCP ports (``laseralign emulate``)
    factory       the ONE place where the device setting picks simulated or serial devices
"""
