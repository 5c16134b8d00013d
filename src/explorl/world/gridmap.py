"""Occupancy grid with the ROS conventions.

``data[iy, ix]`` holds int8 cell values -1 (unknown), 0 (free) or 100 (occupied), with row ``iy = 0`` at
the origin (the bottom of the map image), as in ``nav_msgs/OccupancyGrid``. The origin is the world
pose (x [m], y [m], yaw [rad]) of the outer corner of cell (0, 0).

:meth:`GridMap.window` cuts a rectangle out of a map without moving its cells: the window keeps the
parent's origin and an integer cell ``offset``, so every world coordinate it converts is bitwise the
parent's (a window's cell (i, j) is the parent's cell (i + ox, j + oy)). The decision's costmap,
Dijkstra, frontiers and replans run on the window around the known part of the map
(:func:`known_window`), so their cost follows the known area, not the map's bounding box.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from explorl.core.errors import ExplorlError
from explorl.core.types import CellState


@dataclass(eq=False)
class GridMap:
    """An occupancy grid: ``data`` [H, W] int8, ``resolution`` [m/cell], ``origin`` (x, y, yaw)."""

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset: tuple[int, int] = (0, 0)
    """(ox, oy): cell (0, 0) of ``data`` is cell (ox, oy) of the grid ``origin`` belongs to (a window)"""
    known_box: tuple[int, int, int, int] | None = None
    """(ix0, iy0, ix1, iy1), half-open, in ``data``'s cells: every cell outside it is unknown (None: not
    known, scanned when needed)"""
    _cos: float = field(init=False, repr=False)
    _sin: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.data = np.ascontiguousarray(self.data, dtype=np.int8)
        if self.data.ndim != 2 or self.data.size == 0:
            raise ExplorlError(f"GridMap: data must be a non-empty 2-D array, got shape {self.data.shape}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise ExplorlError(f"GridMap: resolution must be positive, got {self.resolution!r}")
        self.resolution = float(self.resolution)
        self.origin = (float(self.origin[0]), float(self.origin[1]), float(self.origin[2]))
        self.offset = (int(self.offset[0]), int(self.offset[1]))
        self._cos = math.cos(self.origin[2])
        self._sin = math.sin(self.origin[2])

    # -- construction ------------------------------------------------------------------------------
    @staticmethod
    def filled(
        width: int,
        height: int,
        resolution: float,
        origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
        value: int = CellState.UNKNOWN,
    ) -> GridMap:
        return GridMap(np.full((height, width), value, dtype=np.int8), resolution, origin)

    def copy(self) -> GridMap:
        return GridMap(self.data.copy(), self.resolution, self.origin, self.offset, self.known_box)

    def window(self, ix0: int, iy0: int, ix1: int, iy1: int) -> GridMap:
        """The cells [ix0, ix1) x [iy0, iy1) (clipped to the grid) as a map of their own, in the same
        frame: world coordinates convert bitwise as in this map."""
        ix0, iy0 = max(0, ix0), max(0, iy0)
        ix1, iy1 = min(self.width, ix1), min(self.height, iy1)
        if ix1 <= ix0 or iy1 <= iy0:
            raise ExplorlError(
                f"GridMap.window: empty window {(ix0, iy0, ix1, iy1)} of a {self.width}x{self.height} grid"
            )
        box = None
        if self.known_box is not None:
            kx0, ky0, kx1, ky1 = self.known_box
            box = (max(kx0 - ix0, 0), max(ky0 - iy0, 0), min(kx1 - ix0, ix1 - ix0), min(ky1 - iy0, iy1 - iy0))
        return GridMap(
            self.data[iy0:iy1, ix0:ix1],
            self.resolution,
            self.origin,
            (self.offset[0] + ix0, self.offset[1] + iy0),
            box,
        )

    # -- shape -------------------------------------------------------------------------------------
    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @property
    def cell_area_m2(self) -> float:
        return self.resolution * self.resolution

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the grid in the world [m] (axis-aligned hull when yaw != 0)."""
        corners = np.array(
            [[0, 0], [self.width, 0], [0, self.height], [self.width, self.height]], dtype=np.float64
        )
        wx, wy = self.grid_to_world(corners[:, 0], corners[:, 1])
        return float(wx.min()), float(wy.min()), float(wx.max()), float(wy.max())

    # -- masks -------------------------------------------------------------------------------------
    @property
    def free(self) -> np.ndarray:
        return self.data == CellState.FREE

    @property
    def occupied(self) -> np.ndarray:
        return self.data == CellState.OCCUPIED

    @property
    def unknown(self) -> np.ndarray:
        return self.data == CellState.UNKNOWN

    def solid_mask(self) -> np.ndarray:
        """uint8 mask of cells that block rays and the robot: anything not free."""
        return np.ascontiguousarray(self.data != CellState.FREE, dtype=np.uint8)

    def free_area_m2(self) -> float:
        return float(self.free.sum()) * self.cell_area_m2

    def known_area_m2(self) -> float:
        """Known (free or occupied) area [m^2]; counted in :attr:`known_box` when the map carries one
        (every cell outside it is unknown)."""
        data = self.data
        if self.known_box is not None:
            x0, y0, x1, y1 = self.known_box
            if x1 <= x0 or y1 <= y0:
                return 0.0
            data = data[y0:y1, x0:x1]
        return float(np.count_nonzero(data != CellState.UNKNOWN)) * self.resolution**2

    # -- conversions -------------------------------------------------------------------------------
    def world_to_grid(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Continuous grid coordinates (cell units, cell (i, j) spans [i, i+1) x [j, j+1))."""
        dx = np.asarray(x, dtype=np.float64) - self.origin[0]
        dy = np.asarray(y, dtype=np.float64) - self.origin[1]
        gx = (self._cos * dx + self._sin * dy) / self.resolution
        gy = (-self._sin * dx + self._cos * dy) / self.resolution
        if self.offset != (0, 0):  # exact inside the window (an integer off a float at least as large)
            gx, gy = gx - self.offset[0], gy - self.offset[1]
        return gx, gy

    def grid_to_world(self, gx: np.ndarray | float, gy: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        gx = (np.asarray(gx, dtype=np.float64) + self.offset[0]) * self.resolution
        gy = (np.asarray(gy, dtype=np.float64) + self.offset[1]) * self.resolution
        return self.origin[0] + self._cos * gx - self._sin * gy, self.origin[
            1
        ] + self._sin * gx + self._cos * gy

    def world_to_cell(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Integer cell indices (ix, iy) containing the world points (may be out of bounds)."""
        gx, gy = self.world_to_grid(x, y)
        return np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)

    def cell_to_world(self, ix: np.ndarray | int, iy: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates of cell centres."""
        return self.grid_to_world(
            np.asarray(ix, dtype=np.float64) + 0.5, np.asarray(iy, dtype=np.float64) + 0.5
        )

    def in_bounds(self, ix: np.ndarray | int, iy: np.ndarray | int) -> np.ndarray:
        ix = np.asarray(ix)
        iy = np.asarray(iy)
        return (ix >= 0) & (ix < self.width) & (iy >= 0) & (iy < self.height)

    def grid_point(self, x: float, y: float) -> tuple[float, float]:
        """Continuous grid coordinates of one world point (scalar fast path of ``world_to_grid``)."""
        dx, dy = x - self.origin[0], y - self.origin[1]
        gx = (self._cos * dx + self._sin * dy) / self.resolution
        gy = (-self._sin * dx + self._cos * dy) / self.resolution
        return gx - self.offset[0], gy - self.offset[1]

    def cell_index(self, x: float, y: float) -> tuple[int, int] | None:
        """(ix, iy) of the cell holding one world point, or None outside the grid (scalar fast path)."""
        gx, gy = self.grid_point(x, y)
        ix, iy = math.floor(gx), math.floor(gy)
        if ix < 0 or iy < 0 or ix >= self.data.shape[1] or iy >= self.data.shape[0]:
            return None
        return ix, iy

    def value_at(self, x: float, y: float) -> int:
        """Cell value at a world point; points outside the grid read as unknown."""
        cell = self.cell_index(x, y)
        return int(CellState.UNKNOWN) if cell is None else int(self.data[cell[1], cell[0]])

    def clearance_m(self, cap_m: float | None = None, at_least: float | None = None) -> np.ndarray:
        """Distance from each free cell's centre to the nearest non-free cell's boundary [m], 0 elsewhere.

        With ``cap_m``, values are exact below it and read ``cap_m`` above: computed in blocks of rows
        with a halo of the cap (each block's EDT sees every non-free cell nearer than the cap), in
        bounded memory on a big map (the whole map's EDT takes ~24 bytes a cell). With ``at_least``
        (and ``cap_m``), the bool array ``clearance >= at_least`` of those values, block by block: a
        byte a cell instead of eight."""
        res = self.resolution
        free = self.data == CellState.FREE
        if cap_m is None:
            if at_least is not None:
                raise ValueError("clearance_m: at_least needs cap_m")
            edt = ndimage.distance_transform_edt(free) * res
            return np.where(free, np.maximum(edt - 0.5 * res, 0.0), 0.0)
        out: np.ndarray = np.empty(self.data.shape, dtype=np.float64 if at_least is None else np.bool_)
        for r0, r1, edt in _capped_edt_blocks(free, res, cap_m + 0.5 * res):
            clear = np.where(free[r0:r1], np.maximum(edt - 0.5 * res, 0.0), 0.0)
            capped = np.where(edt >= cap_m + 0.5 * res, cap_m, np.minimum(clear, cap_m))
            out[r0:r1] = capped if at_least is None else capped >= at_least
        return out

    def cell_centres(self, rows: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates of every cell centre, each [H, W] (of rows [r0, r1) only, if given)."""
        r0, r1 = rows if rows is not None else (0, self.height)
        iy, ix = np.mgrid[r0:r1, 0 : self.width]
        return self.cell_to_world(ix, iy)

    def row_blocks(self, cells: int = 1 << 20) -> list[tuple[int, int]]:
        """[r0, r1) row ranges of about ``cells`` cells each: per-cell work on a big map in bounded memory."""
        step = max(1, cells // self.width)
        return [(r, min(r + step, self.height)) for r in range(0, self.height, step)]

    def same_frame(self, other: GridMap) -> bool:
        return (
            self.data.shape == other.data.shape
            and math.isclose(self.resolution, other.resolution)
            and np.allclose(self.origin, other.origin)
            and self.offset == other.offset
        )

    def known_bounds(self) -> tuple[int, int, int, int] | None:
        """(ix0, iy0, ix1, iy1), half-open: the smallest box holding every known cell (None if none);
        :attr:`known_box` when the map carries one, else a scan of the grid."""
        if self.known_box is not None:
            x0, y0, x1, y1 = self.known_box
            return None if x1 <= x0 or y1 <= y0 else self.known_box
        known = self.data != CellState.UNKNOWN
        rows = np.flatnonzero(known.any(axis=1))
        if not len(rows):
            return None
        cols = np.flatnonzero(known[rows[0] : rows[-1] + 1].any(axis=0))
        return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


def distance_below(
    mask: np.ndarray, resolution: float, cap_m: float, cells: int = 1 << 20, above: float | None = None
) -> np.ndarray:
    """scipy's ``distance_transform_edt(mask) * resolution`` (from each True cell to the nearest False
    cell's centre [m]), exact below ``cap_m`` and at least ``cap_m`` above it (read as ``cap_m``); with
    ``above`` (below the cap), the bool array ``distance > above`` instead (a byte a cell, not eight).

    Computed in blocks of rows, each with a halo of the cap: a block's EDT sees every False cell nearer
    than the cap, so its values below the cap are the whole array's. The whole array's EDT takes about
    24 bytes a cell at once; this takes that of one block."""
    out: np.ndarray = np.empty(mask.shape, dtype=np.float64 if above is None else np.bool_)
    for r0, r1, edt in _capped_edt_blocks(mask, resolution, cap_m, cells):
        out[r0:r1] = edt if above is None else edt > above
    return out


def _capped_edt_blocks(
    mask: np.ndarray, resolution: float, cap_m: float, cells: int = 1 << 20
) -> Iterator[tuple[int, int, np.ndarray]]:
    """(r0, r1, distances [m] of rows [r0, r1) capped at ``cap_m``), block by block of rows, each
    block's EDT taken with a halo of the cap (see :func:`distance_below`)."""
    h, w = mask.shape
    halo = math.ceil(cap_m / resolution) + 1
    step = max(1, cells // max(w, 1))
    for r0 in range(0, h, step):
        r1 = min(r0 + step, h)
        h0, h1 = max(r0 - halo, 0), min(r1 + halo, h)
        block = mask[h0:h1]
        if block.all():
            yield r0, r1, np.full((r1 - r0, w), cap_m)
            continue
        yield r0, r1, np.minimum(ndimage.distance_transform_edt(block)[r0 - h0 : r1 - h0] * resolution, cap_m)


def known_window(grid: GridMap, margin_m: float, points: np.ndarray | None = None) -> GridMap:
    """``grid`` cut to its known cells and ``points`` [N, 2] (world, e.g. the robot, a goal, lidar hits)
    plus ``margin_m`` and two cells on every side: what a computation sees that treats all unknown space alike
    (the costmap, frontiers, gains within ``margin_m``, and a planner: a path leaving the window through
    unknown space is never shorter than its projection onto the window's unknown border)."""
    box = grid.known_bounds()
    x0, y0, x1, y1 = box if box is not None else (grid.width, grid.height, 0, 0)
    if points is not None and len(points):
        ix, iy = grid.world_to_cell(points[:, 0], points[:, 1])
        x0, y0 = min(x0, int(ix.min())), min(y0, int(iy.min()))
        x1, y1 = max(x1, int(ix.max()) + 1), max(y1, int(iy.max()) + 1)
    if x1 <= x0 or y1 <= y0:
        return grid
    m = math.ceil(margin_m / grid.resolution) + 2
    x0, y0, x1, y1 = max(x0 - m, 0), max(y0 - m, 0), min(x1 + m, grid.width), min(y1 + m, grid.height)
    if (x0, y0, x1, y1) == (0, 0, grid.width, grid.height):
        return grid
    if x1 <= x0 or y1 <= y0:  # the points lie wholly off the grid
        return grid
    return grid.window(x0, y0, x1, y1)
