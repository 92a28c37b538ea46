"""Held-out split: alternating time blocks, fit on the even ones, score on the odd ones.

No sample is both fitted and scored: a prediction segment and its warm-up lie inside one block
(backend/analysis/diagnosis/motor.py ``segment_starts``), and the linear-axis regression uses
the rows of a block only.
"""

from __future__ import annotations

import numpy as np


def alternating_blocks(n: int, block: int) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """[0, n) cut into blocks of ``block`` samples: (fit ranges, score ranges), alternating."""
    if block < 1:
        raise ValueError("block length must be >= 1 sample")
    edges = list(range(0, n, block)) + [n]
    blocks = [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]
    if len(blocks) >= 2 and blocks[-1][1] - blocks[-1][0] < block // 2:
        a, _ = blocks.pop()
        blocks[-1] = (blocks[-1][0], n)
    fit = blocks[0::2]
    score = blocks[1::2]
    if not score:
        raise ValueError(f"log too short for a held-out split ({n} samples, blocks of {block})")
    return fit, score


def indices(ranges: list[tuple[int, int]]) -> np.ndarray:
    return np.concatenate([np.arange(a, b) for a, b in ranges]) if ranges else np.zeros(0, dtype=int)
