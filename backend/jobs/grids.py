"""Grid plans: rectangular (rows x columns, cells switched off for obstacles), circular/flange
(rings x points), free list, Union Jack (the eight lines of a surface plate). mm."""

from __future__ import annotations

import math

from api_schema.jobs import CircularGrid, FreeGrid, GridPoint, RectangularGrid, UnionJackGrid


def union_jack_lines(grid: UnionJackGrid) -> list[tuple[str, list[tuple[float, float]]]]:
    """The eight lines (name, stations) of the Union Jack in Moody's measuring order: the diagonals
    first, then the four edges, then the two centre lines. Corners a (origin), b, c, d go round."""
    x0, y0, lx, wy, n = grid.origin_x_mm, grid.origin_y_mm, grid.length_x_mm, grid.width_y_mm, grid.segments
    a, b, c, d = (x0, y0), (x0 + lx, y0), (x0 + lx, y0 + wy), (x0, y0 + wy)

    def mid(p, q):
        return (p[0] + q[0]) / 2, (p[1] + q[1]) / 2

    def line(p, q):
        return [(p[0] + (q[0] - p[0]) * k / n, p[1] + (q[1] - p[1]) * k / n) for k in range(n + 1)]

    return [("D1", line(a, c)), ("D2", line(b, d)), ("E1", line(a, b)), ("E2", line(b, c)), ("E3", line(c, d)),
            ("E4", line(d, a)), ("C1", line(mid(a, d), mid(b, c))), ("C2", line(mid(a, b), mid(d, c)))]


def _union_jack(grid: UnionJackGrid) -> list[GridPoint]:
    """Every station once (where lines cross, the first line's label): <line>-<station>."""
    seen, pts = set(), []
    tol = 1e-6 * max(grid.length_x_mm, grid.width_y_mm)
    for name, stations in union_jack_lines(grid):
        for k, (x, y) in enumerate(stations):
            key = (round(x / tol), round(y / tol))
            if key in seen:
                continue
            seen.add(key)
            pts.append(GridPoint(x_mm=x, y_mm=y, label=f"{name}-{k}"))
    return pts


def grid_points(grid: RectangularGrid | CircularGrid | FreeGrid | UnionJackGrid) -> list[GridPoint]:
    """The points in measuring order. Rectangular grids go row by row in a serpentine, so the
    operator walks the shortest way; labels are R<row>C<col>, F<ring>.<n>, or the given label."""
    if isinstance(grid, RectangularGrid):
        pts = []
        off = {(r - 1, c - 1) for r, c in grid.cells_off}
        for r in range(grid.rows):
            cols = range(grid.columns) if r % 2 == 0 else range(grid.columns - 1, -1, -1)
            for c in cols:
                if (r, c) in off:  # an obstacle: the serpentine walks on past it
                    continue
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
    if isinstance(grid, UnionJackGrid):
        return _union_jack(grid)
    if isinstance(grid, FreeGrid):
        return [GridPoint(x_mm=p.x_mm, y_mm=p.y_mm, label=p.label or f"P{i + 1}") for i, p in enumerate(grid.points)]
    raise TypeError(f"not a grid: {grid!r}")
