"""The start of an Amanatides-Woo walk through grid cells, shared by the kernels that trace beams cell by
cell (the occupancy grid's scans, the costmap's obstacle layer)."""

from __future__ import annotations

import math

import numba as nb


@nb.njit(cache=True, nogil=True, inline="always")
def walk_start(
    px: float, py: float, dx: float, dy: float
) -> tuple[int, int, int, int, float, float, float, float]:
    """For a ray from (``px``, ``py``) along the unit direction (``dx``, ``dy``), in cell units: its first
    cell (ix, iy), the steps (step_x, step_y), the ray lengths to the first x and y cell borders
    (t_max_x, t_max_y) and between borders (t_dx, t_dy); 1e30 along an axis the ray does not move on."""
    ix = math.floor(px)
    iy = math.floor(py)
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    if dx != 0.0:
        t_max_x = ((ix + 1.0 - px) if dx > 0 else (px - ix)) / abs(dx)
        t_dx = 1.0 / abs(dx)
    else:
        t_max_x = 1e30
        t_dx = 1e30
    if dy != 0.0:
        t_max_y = ((iy + 1.0 - py) if dy > 0 else (py - iy)) / abs(dy)
        t_dy = 1.0 / abs(dy)
    else:
        t_max_y = 1e30
        t_dy = 1e30
    return ix, iy, step_x, step_y, t_max_x, t_max_y, t_dx, t_dy
