"""The device side: both devices' firmware as the host sees them over their links, on one simulated
world. Speaks the frame codec (backend.wire); never imports the host-side drivers (backend.devices).

    core      EmulatorCore: bytes in / bytes out, time passed in, no I/O
    faults    FaultPlan: link drops, reboots, beam blocks and garbling at set emulator times
    server    EmulatorServer: the core on two ptys or TCP ports (``laseralign emulate``)
    worlds    the default simulated world (reference rig, detector placed)
"""
