"""The transmitter's control loop (thesis ch. 4) as pure code: controllers, metrics, design tools."""
