"""Pure geometry and colours of the 3D view: floor coordinates in mm become scene coordinates in m
(x east, y north, z up); deviations are drawn exaggerated so that a 0.05 mm bow is visible over
metres. No I/O: these functions take the API's documents (plain dicts) and return arrays."""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import griddata

BEAM_HEIGHT_M = 0.3  # drawn height of the laser plane above the floor


def diverging_rgb(t: np.ndarray) -> np.ndarray:
    """Blue (t=0) - white (0.5) - red (1), uint8 RGB; the same map as the console's heat map."""
    t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)[..., None]
    lo, mid, hi = (np.array(c, dtype=float) for c in ([33, 102, 172], [247, 247, 247], [178, 24, 43]))
    low = lo + (mid - lo) * (t * 2)
    high = mid + (hi - mid) * ((t - 0.5) * 2)
    return np.where(t < 0.5, low, high).round().astype(np.uint8)


def deviation_colours(dev_mm: np.ndarray) -> tuple[np.ndarray, float]:
    """Colours of deviations on a symmetric scale +-lim; returns (rgb, lim_mm)."""
    dev = np.asarray(dev_mm, dtype=float)
    lim = float(np.max(np.abs(dev))) if dev.size else 0.0
    lim = max(lim, 1e-9)
    return diverging_rgb(0.5 + dev / (2 * lim)), lim


def exaggeration(xy_mm: np.ndarray, dev_mm: np.ndarray, fraction: float = 0.1) -> float:
    """Metres of drawn height per mm of deviation, so that the largest deviation is drawn at
    ``fraction`` of the grid's span."""
    span_m = float(np.ptp(xy_mm, axis=0).max()) / 1000.0 if len(xy_mm) > 1 else 1.0
    lim = float(np.max(np.abs(dev_mm))) if len(dev_mm) else 0.0
    return fraction * max(span_m, 0.5) / max(lim, 1e-6)


def beam_segment(tx_mm: tuple[float, float], heading_rad: float, theta_rad: float, length_m: float) -> np.ndarray:
    """The beam as one segment (1, 2, 3) in m: from the transmitter along heading + head angle."""
    a = heading_rad + theta_rad
    x0, y0 = tx_mm[0] / 1000.0, tx_mm[1] / 1000.0
    return np.array([[[x0, y0, BEAM_HEIGHT_M],
                      [x0 + length_m * math.cos(a), y0 + length_m * math.sin(a), BEAM_HEIGHT_M]]])


def sweep_fan(tx_mm: tuple[float, float], heading_rad: float, thetas_rad: np.ndarray, length_m: float) -> np.ndarray:
    """Segments (N, 2, 3) of the recent beam directions: the sweep's trail."""
    if len(thetas_rad) == 0:
        return np.zeros((0, 2, 3))
    return np.concatenate([beam_segment(tx_mm, heading_rad, float(t), length_m) for t in thetas_rad])


def detector_position_m(tx_mm: tuple[float, float], heading_rad: float, distance_m: float,
                        bearing_rad: float) -> np.ndarray:
    """Where the localization put the detector: distance L along bearing theta from the transmitter
    (bearing measured from the transmitter's heading, as the localization reports it)."""
    a = heading_rad + bearing_rad
    return np.array([tx_mm[0] / 1000.0 + distance_m * math.cos(a), tx_mm[1] / 1000.0 + distance_m * math.sin(a),
                     BEAM_HEIGHT_M])


def surface_mesh(xy_mm: np.ndarray, dev_mm: np.ndarray, exag_m_per_mm: float, n: int = 40):
    """Interpolated deviation surface over the measured points' bounding box: linear inside their
    convex hull, nearest outside it. Returns (vertices (V, 3) m, faces (F, 3), colours (V, 3) uint8)
    or None with fewer than three points."""
    xy = np.asarray(xy_mm, dtype=float)
    dev = np.asarray(dev_mm, dtype=float)
    if len(xy) < 3 or np.ptp(xy[:, 0]) == 0 or np.ptp(xy[:, 1]) == 0:
        return None
    gx, gy = np.meshgrid(np.linspace(xy[:, 0].min(), xy[:, 0].max(), n), np.linspace(xy[:, 1].min(),
                                                                                     xy[:, 1].max(), n))
    try:
        z = griddata(xy, dev, (gx, gy), method="linear")
    except Exception:  # degenerate (collinear) points: qhull refuses
        z = np.full(gx.shape, np.nan)
    near = griddata(xy, dev, (gx, gy), method="nearest")
    z = np.where(np.isnan(z), near, z)
    verts = np.column_stack([gx.ravel() / 1000.0, gy.ravel() / 1000.0, z.ravel() * exag_m_per_mm])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    lim = float(np.max(np.abs(dev)))
    colours = diverging_rgb(0.5 + z.ravel() / (2 * max(lim, 1e-9)))
    return verts, faces, colours


def colour_bar(height: int = 160, width: int = 24) -> np.ndarray:
    """An image (H, W, 3) of the colour scale, high at the top."""
    t = np.linspace(1.0, 0.0, height)[:, None].repeat(width, axis=1)
    return diverging_rgb(t)


def deviations_by_index(results: dict, reference: str = "least-squares") -> dict[int, float]:
    """Point index -> deviation (mm) from a results document of ``GET /jobs/{id}/results``."""
    ref = (results or {}).get("references", {}).get(reference)
    if not ref:
        return {}
    return {int(i): float(d) for i, d in zip(ref["point_rows"], ref["deviations_mm"], strict=True)}
