"""Job fields for tests whose subject is not the rough-setup search (restarts, shutdowns, links,
durability): the simulator's transmitter heading (0) entered exactly, no tolerance, so the first
point is found with a narrow window instead of the dwell-limited ±15° search (~10-20 s of real time
per job). The rough search itself is tested in tests/backend/jobs/test_grid_plan.py and
tests/backend/localization; the link-fault tests keep the rough defaults (their faults are timed
against them)."""

KNOWN_POSE = {"transmitter_heading_rad": 0.0, "transmitter_position_tolerance_mm": 0.0,
              "transmitter_heading_tolerance_rad": 0.0}
