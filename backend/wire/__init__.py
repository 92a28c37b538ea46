"""The wire protocol's frame codec (docs/protocol.md), beneath both sides of the link: the host's
drivers (backend.devices) and the device side (backend.emulator) import it; it imports neither."""
