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


NESTED_PATTERN = ("fit", "choice", "fit", "test")


def run_blocks(runs: list[tuple[int, int]], block: int,
               pattern: tuple[str, ...] = ("fit", "score")) -> dict[str, list[tuple[int, int]]]:
    """Each run cut into blocks of ``block`` samples (a short last block joins its neighbour),
    labelled by ``pattern`` in turn, the count carried over from run to run so that short runs
    still alternate. No block crosses a run boundary.

    Nested split (``NESTED_PATTERN``): the effects are fitted on the fit blocks, the model is
    chosen on the choice blocks and the error it leaves is reported on the test blocks, which
    no choice saw."""
    if block < 1:
        raise ValueError("block length must be >= 1 sample")
    out: dict[str, list[tuple[int, int]]] = {p: [] for p in pattern}
    k = 0
    for a, b in runs:
        edges = list(range(a, b, block)) + [b]
        blocks = [(x, y) for x, y in zip(edges[:-1], edges[1:], strict=True) if y > x]
        if len(blocks) >= 2 and blocks[-1][1] - blocks[-1][0] < block // 2:
            blocks.pop()
            blocks[-1] = (blocks[-1][0], b)
        for blk in blocks:
            out[pattern[k % len(pattern)]].append(blk)
            k += 1
    missing = [p for p in dict.fromkeys(pattern) if not out[p]]
    if missing:
        n = sum(b - a for a, b in runs)
        raise ValueError(f"log too short for a held-out split ({n} samples, blocks of {block}): "
                         f"no {', '.join(missing)} block")
    return out
