"""Compiled cell-to-cell mappings between two grids and a pose: what the evaluation builds once per
episode (the truth resampled onto the map's cells, the coverage references), done cell by cell with
:class:`~explorl.world.gridmap.GridMap`'s conversions operation by operation, so the same bits as its
numpy arithmetic, without its per-cell temporaries (the numpy passes cost ~25 ms of an aws_house
episode's set-up and summary, now ~5 ms; the whole episode takes ~2 s).

A grid's frame is passed as ``geo`` = (origin x, origin y, cos, sin of the origin's yaw, resolution,
offset x, offset y) (:func:`geometry`); a pose as (x, y, cos, sin) with the cosine and sine computed
by numpy, as :func:`~explorl.core.types.compose_poses` computes them.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from explorl.core.types import CellState
from explorl.world.gridmap import GridMap

_FREE = int(CellState.FREE)
_OCCUPIED = int(CellState.OCCUPIED)


def geometry(grid: GridMap) -> np.ndarray:
    """``grid``'s frame as the kernels take it (module docstring)."""
    (ox, oy, _), (dx, dy) = grid.origin, grid.offset
    return np.array([ox, oy, grid._cos, grid._sin, grid.resolution, dx, dy], dtype=np.float64)


def pose_rotation(x: float, y: float, yaw: float) -> np.ndarray:
    """(x, y, cos, sin) of a pose, the cosine and sine as numpy's ``compose_poses`` takes them."""
    a = np.array([x, y, yaw], dtype=np.float64)
    return np.array([a[0], a[1], np.cos(a[..., 2]), np.sin(a[..., 2])], dtype=np.float64)


@nb.njit(cache=True, nogil=True, inline="always")
def _to_world(geo: np.ndarray, gx: float, gy: float) -> tuple[float, float]:
    """``GridMap.grid_to_world`` of one point (continuous cell units)."""
    gx = (gx + geo[5]) * geo[4]
    gy = (gy + geo[6]) * geo[4]
    return geo[0] + geo[2] * gx - geo[3] * gy, geo[1] + geo[3] * gx + geo[2] * gy


@nb.njit(cache=True, nogil=True, inline="always")
def cell_centre(geo: np.ndarray, ix: int, iy: int) -> tuple[float, float]:
    """``GridMap.cell_to_world`` of one cell (the world position of its centre)."""
    return _to_world(geo, ix + 0.5, iy + 0.5)


@nb.njit(cache=True, nogil=True, inline="always")
def to_cell(geo: np.ndarray, x: float, y: float) -> tuple[int, int]:
    """``GridMap.world_to_cell`` of one point (may be out of bounds)."""
    dx = x - geo[0]
    dy = y - geo[1]
    gx = (geo[2] * dx + geo[3] * dy) / geo[4]
    gy = (-geo[3] * dx + geo[2] * dy) / geo[4]
    if geo[5] != 0.0 or geo[6] != 0.0:
        gx, gy = gx - geo[5], gy - geo[6]
    return math.floor(gx), math.floor(gy)


@nb.njit(cache=True, nogil=True, inline="always")
def _compose(p: np.ndarray, x: float, y: float) -> tuple[float, float]:
    """The position of ``compose_poses(pose, (x, y, 0))``, ``p`` = (x, y, cos, sin)."""
    return p[0] + p[2] * x - p[3] * y, p[1] + p[3] * x + p[2] * y


@nb.njit(cache=True, nogil=True)
def truth_on_cells(
    truth: np.ndarray, tgeo: np.ndarray, ggeo: np.ndarray, h: int, w: int, start: np.ndarray, offs: np.ndarray
) -> np.ndarray:
    """[h, w] int8: each cell of the grid ``ggeo`` free when every one of its k x k samples (at
    ``offs`` within the cell) lands on a free cell of ``truth`` (frame ``tgeo``) through the pose
    ``start`` (map frame -> truth frame), else occupied (outside the truth counts as solid)."""
    th, tw = truth.shape
    out = np.empty((h, w), dtype=np.int8)
    k = offs.shape[0]
    for iy in range(h):
        for ix in range(w):
            solid = False
            for a in range(k):
                for b in range(k):
                    mx, my = _to_world(ggeo, ix + offs[b], iy + offs[a])
                    wx, wy = _compose(start, mx, my)
                    cx, cy = to_cell(tgeo, wx, wy)
                    if not (0 <= cx < tw and 0 <= cy < th) or truth[cy, cx] != _FREE:
                        solid = True
                        break
                if solid:
                    break
            out[iy, ix] = _OCCUPIED if solid else _FREE
    return out


@nb.njit(cache=True, nogil=True, inline="always")
def _bit(packed: np.ndarray, x: int, y: int) -> bool:
    """Cell (x, y) of a ``np.packbits(mask, axis=1)`` array."""
    return ((packed[y, x >> 3] >> (7 - (x & 7))) & 1) != 0


@nb.njit(cache=True, nogil=True)
def count_centres(
    packed: np.ndarray, tw: int, tgeo: np.ndarray, inv: np.ndarray, ggeo: np.ndarray, weights: np.ndarray
) -> None:
    """``weights[iy, ix]`` += how many set cells of the packed truth mask (``tw`` columns, frame
    ``tgeo``) have their centre in the grid cell (ix, iy) of ``ggeo``, through the pose ``inv``
    (truth frame -> map frame)."""
    gh, gw = weights.shape
    for ry in range(packed.shape[0]):
        for rx in range(tw):
            if not _bit(packed, rx, ry):
                continue
            wx, wy = cell_centre(tgeo, rx, ry)
            mx, my = _compose(inv, wx, wy)
            cx, cy = to_cell(ggeo, mx, my)
            if 0 <= cx < gw and 0 <= cy < gh:
                weights[cy, cx] += 1


@nb.njit(cache=True, nogil=True)
def keep_centres_in(
    ref: np.ndarray, ggeo: np.ndarray, spawn: np.ndarray, packed: np.ndarray, tw: int, tgeo: np.ndarray
) -> None:
    """Clear every set cell of ``ref`` (frame ``ggeo``) whose centre, through ``spawn`` (map frame ->
    truth frame), does not land on a set cell of the packed truth mask (``tw`` columns, frame
    ``tgeo``)."""
    th = packed.shape[0]
    h, w = ref.shape
    for iy in range(h):
        for ix in range(w):
            if not ref[iy, ix]:
                continue
            mx, my = cell_centre(ggeo, ix, iy)
            wx, wy = _compose(spawn, mx, my)
            tx, ty = to_cell(tgeo, wx, wy)
            if not (0 <= tx < tw and 0 <= ty < th and _bit(packed, tx, ty)):
                ref[iy, ix] = False
