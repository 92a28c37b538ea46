"""The deviation map of a report: deviations from the reference plane over the floor, filled
contours between the points (where they span an area) and the points coloured on a diverging scale
symmetric about zero, with its colour bar in mm. PNG bytes, matplotlib's object API (no pyplot state)."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure


def deviation_map_png(x_mm, y_mm, dev_mm, labels, excluded_xy=(), dpi: int = 150) -> bytes:
    x, y, d = (np.asarray(v, dtype=float) for v in (x_mm, y_mm, dev_mm))
    fig = Figure(figsize=(6.4, 4.4), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    lim = max(float(np.max(np.abs(d))) if len(d) else 0.0, 1e-6)
    norm = TwoSlopeNorm(vmin=-lim, vcenter=0.0, vmax=lim)
    spans = len(x) >= 3 and np.linalg.matrix_rank(np.column_stack([x - x.mean(), y - y.mean()])) == 2
    if spans:
        try:
            ax.tricontourf(x, y, d, levels=21, cmap="RdBu_r", norm=norm, alpha=0.85)
        except (ValueError, RuntimeError):  # a degenerate triangulation: the points alone
            pass
    sc = ax.scatter(x, y, c=d, cmap="RdBu_r", norm=norm, s=46, edgecolors="k", linewidths=0.6, zorder=3)
    for xi, yi, lab in zip(x, y, labels, strict=True):  # labels are text, never mathtext
        ax.annotate(str(lab), (xi, yi), xytext=(4, 4), textcoords="offset points", fontsize=7, parse_math=False)
    for ex, ey in excluded_xy:
        ax.plot([ex], [ey], marker="x", color="#555", markersize=8, zorder=4)
    cb = fig.colorbar(sc, ax=ax)
    cb.set_label("deviation from the reference plane (mm)")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
