"""Occupancy grid with the ROS conventions.

``data[iy, ix]`` holds int8 cell values -1 (unknown), 0 (free) or 100 (occupied), with row ``iy = 0`` at
the origin (the bottom of the map image), as in ``nav_msgs/OccupancyGrid``. The origin is the world
pose (x [m], y [m], yaw [rad]) of the outer corner of cell (0, 0).
"""

from __future__ import annotations

import math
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
        return GridMap(self.data.copy(), self.resolution, self.origin)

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

    # -- conversions -------------------------------------------------------------------------------
    def world_to_grid(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Continuous grid coordinates (cell units, cell (i, j) spans [i, i+1) x [j, j+1))."""
        dx = np.asarray(x, dtype=np.float64) - self.origin[0]
        dy = np.asarray(y, dtype=np.float64) - self.origin[1]
        gx = (self._cos * dx + self._sin * dy) / self.resolution
        gy = (-self._sin * dx + self._cos * dy) / self.resolution
        return gx, gy

    def grid_to_world(self, gx: np.ndarray | float, gy: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        gx = np.asarray(gx, dtype=np.float64) * self.resolution
        gy = np.asarray(gy, dtype=np.float64) * self.resolution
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
        return (self._cos * dx + self._sin * dy) / self.resolution, (
            -self._sin * dx + self._cos * dy
        ) / self.resolution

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

    def clearance_m(self) -> np.ndarray:
        """Distance from each free cell's centre to the nearest non-free cell's boundary [m], 0 elsewhere."""
        free = self.data == CellState.FREE
        edt = ndimage.distance_transform_edt(free) * self.resolution
        return np.where(free, np.maximum(edt - 0.5 * self.resolution, 0.0), 0.0)

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates of every cell centre, each [H, W]."""
        iy, ix = np.mgrid[0 : self.height, 0 : self.width]
        return self.cell_to_world(ix, iy)

    def same_frame(self, other: GridMap) -> bool:
        return (
            self.data.shape == other.data.shape
            and math.isclose(self.resolution, other.resolution)
            and np.allclose(self.origin, other.origin)
        )
