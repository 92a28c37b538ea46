"""What every example shares: --base-url / --token, and the client on the path from a checkout."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--base-url", default="http://127.0.0.1:8000", help="the service (default %(default)s)")
    p.add_argument("--token", required=True, help="a bearer token (`laseralign token create`)")
    # where the transmitter stands on the floor, as the operator enters it (the served simulator's
    # transmitter stands at -1500, -1500 mm, heading 0: LASERALIGN_SIM_TX_X_MM / _Y_MM)
    p.add_argument("--transmitter-x-mm", type=float, default=-1500.0)
    p.add_argument("--transmitter-y-mm", type=float, default=-1500.0)
    return p
