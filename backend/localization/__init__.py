"""Detector localization (issue 4, thesis ch. 5, §6.2, ch. 7 RQ2): pure estimators, their error
models, pose registration and the feasibility map. The plans that move the head live in
``backend.plans.localize``; they call into this package and nothing here touches a device.

Modules: ``geometry`` (speeds, windows, lower bounds), ``log`` (what a plan has received),
``estimators`` (M2, S1, S2, M1, span, sweep-time and slope methods with error models), ``pose``
(transmitter pose from located points), ``feasibility`` (Tables 6.3/6.4 and the Monte Carlo map),
``plots`` (PNG figures of the map).
"""
