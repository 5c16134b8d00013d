"""The start of an Amanatides-Woo walk through grid cells, shared by the kernels that trace beams cell by
cell (the occupancy grid's scans, the costmap's obstacle layer)."""

from __future__ import annotations

import math

import numba as nb


@nb.njit(cache=True, nogil=True, inline="always")
def _axis_start(p: float, i: int, d: float) -> tuple[float, float]:
    """Along one axis, for a ray at ``p`` in cell ``i`` moving ``d`` per unit length: the ray length to
    the first cell border and between borders (1e30 when it does not move on that axis)."""
    if d == 0.0:
        return 1e30, 1e30
    return ((i + 1.0 - p) if d > 0 else (p - i)) / abs(d), 1.0 / abs(d)


@nb.njit(cache=True, nogil=True, inline="always")
def walk_start(
    px: float, py: float, dx: float, dy: float
) -> tuple[int, int, int, int, float, float, float, float]:
    """For a ray from (``px``, ``py``) along the unit direction (``dx``, ``dy``), in cell units: its first
    cell (ix, iy), the steps (step_x, step_y), the ray lengths to the first x and y cell borders
    (t_max_x, t_max_y) and between borders (t_dx, t_dy); 1e30 along an axis the ray does not move on."""
    ix = math.floor(px)
    iy = math.floor(py)
    t_max_x, t_dx = _axis_start(px, ix, dx)
    t_max_y, t_dy = _axis_start(py, iy, dy)
    return ix, iy, 1 if dx > 0 else -1, 1 if dy > 0 else -1, t_max_x, t_max_y, t_dx, t_dy
