"""Grid plans: rectangular (rows x columns), circular/flange (rings x points), free list. mm."""

from __future__ import annotations

import math

from api_schema.jobs import CircularGrid, FreeGrid, GridPoint, RectangularGrid


def grid_points(grid: RectangularGrid | CircularGrid | FreeGrid) -> list[GridPoint]:
    """The points in measuring order. Rectangular grids go row by row in a serpentine, so the
    operator walks the shortest way; labels are R<row>C<col>, F<ring>.<n>, or the given label."""
    if isinstance(grid, RectangularGrid):
        pts = []
        for r in range(grid.rows):
            cols = range(grid.columns) if r % 2 == 0 else range(grid.columns - 1, -1, -1)
            for c in cols:
                pts.append(GridPoint(x_mm=grid.origin_x_mm + c * grid.spacing_x_mm,
                                     y_mm=grid.origin_y_mm + r * grid.spacing_y_mm, label=f"R{r + 1}C{c + 1}"))
        return pts
    if isinstance(grid, CircularGrid):
        pts = []
        for i, radius in enumerate(grid.radii_mm):
            for k in range(grid.points_per_ring):
                a = grid.start_angle_rad + 2 * math.pi * k / grid.points_per_ring
                pts.append(GridPoint(x_mm=grid.centre_x_mm + radius * math.cos(a),
                                     y_mm=grid.centre_y_mm + radius * math.sin(a), label=f"F{i + 1}.{k + 1}"))
        return pts
    if isinstance(grid, FreeGrid):
        return [GridPoint(x_mm=p.x_mm, y_mm=p.y_mm, label=p.label or f"P{i + 1}") for i, p in enumerate(grid.points)]
    raise TypeError(f"not a grid: {grid!r}")
