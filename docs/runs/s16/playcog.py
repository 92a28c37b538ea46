"""The detent test beside a play with a head-side reading, at shifted motor angles (issue 12, sixteenth session).

usage: CODE=dir DUR=10 python playcog.py GEN:SEED:I ...
Captures the detent inputs (capture.captured), then runs detent.detent_evidence with the motor angle shifted to
the driving flank by s x the true play (s = 0, 0.5, 1, -1, 1.5; needs play_shift.patch in the CODE tree); one
line per case and shift: found, p (true p), share, t, crossed t."""
import os, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from capture import captured  # capture.py puts CODE first on the path

from backend.analysis.diagnosis import detent as D

dur = float(os.environ.get("DUR", 10.0))
for spec in sys.argv[1:]:
    rec = captured(spec, dur)
    gen, seed, i, eff, data, drive, bl = (rec[k] for k in ("gen", "seed", "i", "eff", "data", "drive", "blocks"))
    b = eff.get("backlash", {})
    width = b.get("width_head_rad", b.get("band_head_rad", 0.0)) * drive.gear_ratio
    tp = (eff.get("cogging_torque") or {})
    for s in (0.0, 0.5, 1.0, -1.0, 1.5):
        ev = D.detent_evidence(data, bl["fit"], data, bl["choice"], drive, s * width)
        print(gen, seed, i, f"s={s:+.1f} found={ev['found']} p={ev.get('periods_per_rev', 0):.0f} "
              f"(true {tp.get('periods_per_rev', tp.get('per_rev'))}) share={ev.get('share_fit', 0):.2f} "
              f"t={ev.get('t', 0):.1f} tx={ev.get('t_crossed', float('nan')):.1f}", flush=True)
