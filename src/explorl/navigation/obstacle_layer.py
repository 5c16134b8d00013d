"""costmap_2d's obstacle layer: lidar hits kept in a grid until a later beam passes through them.

move_base's global costmap (the original system's planner) marks every lidar return in its obstacle
layer and clears the cells each beam passes through (``marking`` and ``clearing`` on its scan
source), so what the lidar saw stays in the costmap when the robot turns or drives away. The depth
fan that builds the SLAM map leaves stretches of wall unknown where it saw them only at a glancing
angle, and the planner may cross unknown cells; with only the latest scan in the costmap, it routed
through such a stretch whenever the lidar was not looking, and frontiers behind it (outside the
building) stayed candidates until a trip there failed. With the layer, a wall the lidar has seen
stays shut.

A mark is placed at the pose estimate of its scan and stays there; the SLAM map is rebuilt when a loop
closure moves it. A mark the corrected map holds free is therefore taken for stale (a wall seen from a
pose that was off by a metre lay across a corridor, and every frontier beyond it was unreachable): the
costmap takes the marks on cells the map does not hold free (:meth:`ObstacleLayer.points` with
``unless_free``), plus the latest scan in full, as before the layer.

The layer lives in the frame and cells of a map (:class:`~explorl.world.gridmap.GridMap`, rotation
included); a map that grows (ROS) is followed with :meth:`ObstacleLayer.follow`. Its array is
``np.zeros``, whose pages the OS commits only where the lidar writes, so its memory follows the
explored area rather than the map's bounding box.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from explorl.core.types import CellState
from explorl.world.frame_kernels import cell_centre
from explorl.world.frame_kernels import geometry as frame_geometry
from explorl.world.grid_walk import walk_start
from explorl.world.gridmap import GridMap

_BIG = np.iinfo(np.int64).max
_FREE = int(CellState.FREE)


@nb.njit(cache=True, nogil=True)
def _trace(cells: np.ndarray, sx: float, sy: float, ex: np.ndarray, ey: np.ndarray, hit: np.ndarray,
           box: np.ndarray) -> int:  # fmt: skip
    """Clear the cells every beam from (sx, sy) passes through (grid units; the end cell of a beam
    without a return too), then mark the end cells of the returns; ``box`` grows to hold every mark.
    Returns how many cells changed."""
    h, w = cells.shape
    changed = 0
    for b in range(ex.shape[0]):
        dx, dy = ex[b] - sx, ey[b] - sy
        length = math.hypot(dx, dy)
        if length == 0.0:
            continue
        dx, dy = dx / length, dy / length
        tx, ty = math.floor(ex[b]), math.floor(ey[b])
        ix, iy, step_x, step_y, t_max_x, t_max_y, t_dx, t_dy = walk_start(sx, sy, dx, dy)
        while True:
            end = (ix == tx and iy == ty) or min(t_max_x, t_max_y) > length
            if end and hit[b]:
                break
            if 0 <= ix < w and 0 <= iy < h and cells[iy, ix]:
                cells[iy, ix] = 0
                changed += 1
            if end:
                break
            if t_max_x < t_max_y:
                ix += step_x
                t_max_x += t_dx
            else:
                iy += step_y
                t_max_y += t_dy
    for b in range(ex.shape[0]):
        if not hit[b]:
            continue
        ix, iy = math.floor(ex[b]), math.floor(ey[b])
        if 0 <= ix < w and 0 <= iy < h and not cells[iy, ix]:
            cells[iy, ix] = 1
            changed += 1
            box[0], box[1] = min(box[0], ix), min(box[1], iy)
            box[2], box[3] = max(box[2], ix + 1), max(box[3], iy + 1)
    return changed


@nb.njit(cache=True, nogil=True)
def _update(cells: np.ndarray, sx: float, sy: float, ends: np.ndarray, hit: np.ndarray, geo: np.ndarray,
            box: np.ndarray) -> int:  # fmt: skip
    """:func:`_trace` of the beams ending at ``ends`` [B, 2] (map frame), converted to grid units as
    :meth:`GridMap.world_to_grid` converts them, operation by operation (the same bits): ``geo`` =
    (origin x, origin y, cos, sin of the origin's yaw, resolution, offset x, offset y)."""
    ox, oy, c, s, res, offx, offy = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5], geo[6]
    n = ends.shape[0]
    ex = np.empty(n)
    ey = np.empty(n)
    for b in range(n):
        dx = ends[b, 0] - ox
        dy = ends[b, 1] - oy
        ex[b] = (c * dx + s * dy) / res
        ey[b] = (-s * dx + c * dy) / res
        if offx != 0.0 or offy != 0.0:
            ex[b] -= offx
            ey[b] -= offy
    return _trace(cells, sx, sy, ex, ey, hit, box)


@nb.njit(cache=True, nogil=True)
def _marked_points(
    cells: np.ndarray, data: np.ndarray, x0: int, y0: int, x1: int, y1: int, geo: np.ndarray
) -> np.ndarray:
    """[N, 2] the centres of the marked cells of [x0, x1) x [y0, y1) that ``data`` does not hold free,
    row by row (``np.nonzero``'s order), each as ``GridMap.cell_to_world`` converts it (frame ``geo``):
    :meth:`ObstacleLayer.points` with a map, in one pass and a fill, where numpy took five passes over
    the marks' box (~150 us a call on the house, twice a decision)."""
    n = 0
    for iy in range(y0, y1):
        for ix in range(x0, x1):
            if cells[iy, ix] and data[iy, ix] != _FREE:
                n += 1
    out = np.empty((n, 2))
    k = 0
    for iy in range(y0, y1):
        for ix in range(x0, x1):
            if cells[iy, ix] and data[iy, ix] != _FREE:
                out[k, 0], out[k, 1] = cell_centre(geo, ix, iy)
                k += 1
    return out


class ObstacleLayer:
    """The lidar's persistent obstacle cells: ``width`` x ``height`` cells of ``resolution`` [m] with
    cell (0, 0) at ``origin`` (x, y, yaw), as in a :class:`~explorl.world.gridmap.GridMap`."""

    def __init__(
        self, resolution: float, origin: tuple[float, float, float], width: int, height: int
    ) -> None:
        self.geometry = GridMap(np.zeros((1, 1), np.int8), resolution, origin)
        """the frame (its one cell is not used)"""
        g = self.geometry
        self._geo = frame_geometry(g)
        """what :func:`_update` converts beam ends to grid units with"""
        self.shape = (int(height), int(width))
        self.cells = np.zeros(self.shape, dtype=np.uint8)
        self._box = np.array([_BIG, _BIG, -1, -1], dtype=np.int64)
        """(ix0, iy0, ix1, iy1), half-open: every marked cell lies in it"""
        self.version = 0
        self._points: np.ndarray | None = None

    @staticmethod
    def like(grid: GridMap) -> ObstacleLayer:
        """An empty layer in ``grid``'s frame and cells."""
        return ObstacleLayer(grid.resolution, grid.origin, grid.width, grid.height)

    # -- input ----------------------------------------------------------------------------------------
    def update(self, x: float, y: float, ends_xy: np.ndarray, hit: np.ndarray) -> None:
        """One scan from the sensor at (``x``, ``y``) with beam ends ``ends_xy`` [B, 2] (map frame)
        and ``hit`` [B] (a return, not the range limit)."""
        if not len(ends_xy):
            return
        sx, sy = self.geometry.grid_point(x, y)
        n = _update(
            self.cells, sx, sy, np.ascontiguousarray(ends_xy, dtype=np.float64),
            np.ascontiguousarray(hit, dtype=np.bool_), self._geo, self._box,
        )  # fmt: skip
        if n:
            self._changed()

    def clear_within(self, x: float, y: float, radius_m: float) -> None:
        """Forget every mark within ``radius_m`` of (``x``, ``y``) (move_base's clearing recovery, here
        where the latest scan stands in for the layer)."""
        pts = self.points()
        if not len(pts):
            return
        near = np.hypot(pts[:, 0] - x, pts[:, 1] - y) <= radius_m
        if near.any():
            ix, iy = self.geometry.world_to_cell(pts[near, 0], pts[near, 1])
            self.cells[iy, ix] = 0
            self._changed()

    def clear(self) -> None:
        if self._box[2] > self._box[0]:
            x0, y0, x1, y1 = (int(v) for v in self._box)
            self.cells[y0:y1, x0:x1] = 0
        self._box[:] = (_BIG, _BIG, -1, -1)
        self._changed()

    def follow(self, grid: GridMap) -> ObstacleLayer:
        """This layer in ``grid``'s frame and size (the layer itself when they match): with the same
        resolution and rotation each mark moves to the new cell holding its old cell's centre (a map
        that grew), else the layer starts empty."""
        g = self.geometry
        same_cells = grid.resolution == g.resolution and grid.origin[2] == g.origin[2]
        if same_cells and grid.origin == g.origin and self.shape == (grid.height, grid.width):
            return self
        new = ObstacleLayer.like(grid)
        pts = self.points()
        if len(pts) and same_cells:
            ix, iy = new.geometry.world_to_cell(pts[:, 0], pts[:, 1])
            ok = (ix >= 0) & (iy >= 0) & (ix < grid.width) & (iy < grid.height)
            new.cells[iy[ok], ix[ok]] = 1
            if ok.any():
                new._box[:] = (ix[ok].min(), iy[ok].min(), ix[ok].max() + 1, iy[ok].max() + 1)
            new._changed()
        return new

    # -- output ---------------------------------------------------------------------------------------
    def points(self, unless_free: GridMap | None = None) -> np.ndarray:
        """[N, 2] centres of the marked cells (map frame); with ``unless_free``, a map in this layer's
        frame and cells, only those it does not hold free (cached until the layer changes, without)."""
        x0, y0, x1, y1 = (int(v) for v in self._box)
        if x1 <= x0 or y1 <= y0:
            return np.zeros((0, 2))
        if unless_free is None:
            if self._points is None:
                self._points = self._centres(self.cells[y0:y1, x0:x1], x0, y0)
            return self._points
        g, shape = self.geometry, (unless_free.height, unless_free.width)
        if shape != self.shape or unless_free.offset != (0, 0):
            raise ValueError(f"ObstacleLayer: a map of {shape} cells, the layer has {self.shape}")
        if unless_free.resolution != g.resolution or unless_free.origin != g.origin:
            raise ValueError(
                f"ObstacleLayer: a map at {unless_free.origin} with {unless_free.resolution} m cells,"
                f" the layer is at {g.origin} with {g.resolution} m cells"
            )
        return _marked_points(self.cells, unless_free.data, x0, y0, x1, y1, self._geo)

    def points_beyond(
        self, x: float, y: float, radius_m: float, unless_free: GridMap | None = None
    ) -> np.ndarray:
        """The marked cells farther than ``radius_m`` from (``x``, ``y``) (``unless_free``: as in
        :meth:`points`)."""
        pts = self.points(unless_free)
        return pts[np.hypot(pts[:, 0] - x, pts[:, 1] - y) > radius_m]

    def _centres(self, marked: np.ndarray, x0: int, y0: int) -> np.ndarray:
        iy, ix = np.nonzero(marked)
        wx, wy = self.geometry.cell_to_world(ix + x0, iy + y0)
        return np.column_stack([wx, wy])

    def __len__(self) -> int:
        return len(self.points())

    def _changed(self) -> None:
        self.version += 1
        self._points = None
