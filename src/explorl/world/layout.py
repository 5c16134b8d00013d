"""Vector world layouts and their rasterisation into ground-truth occupancy grids.

A layout is a floor (union of room shapes: free space before anything is placed), walls carved out of
it (partitions with their doorways left open, wall notches) and obstacles (furniture, shelves), all in
metres in the world frame. Cells whose centre lies on the floor and in no wall or obstacle are free;
everything else is solid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from explorl.core.types import CellState, Pose2
from explorl.world.gridmap import GridMap
from explorl.world.shapes import Shape, union_mask


@dataclass(frozen=True, slots=True)
class Item:
    """A named obstacle (furniture, shelf, column...)."""

    name: str
    shape: Shape


@dataclass(frozen=True)
class Layout:
    name: str
    floor: tuple[Shape, ...]
    """room shapes whose union is the floor [m]"""
    walls: tuple[Shape, ...] = ()
    """wall pieces carved out of the floor [m]"""
    obstacles: tuple[Item, ...] = ()
    """furniture and shelves [m]"""
    spawn: Pose2 = field(default_factory=lambda: Pose2(0.0, 0.0, 0.0))
    """robot start pose; the map frame of every run"""
    low_texture: tuple[Shape, ...] = ()
    """regions whose surfaces carry almost no visual features (blank walls)"""
    route: tuple[tuple[float, float], ...] = ()
    """waypoints [m] of a scripted drive through the world (straight segments)"""
    margin_m: float = 0.5
    """solid border added around the floor when rasterising [m]"""

    def bbox(self) -> tuple[float, float, float, float]:
        boxes = np.array([s.bbox() for s in self.floor])
        return (
            float(boxes[:, 0].min()),
            float(boxes[:, 1].min()),
            float(boxes[:, 2].max()),
            float(boxes[:, 3].max()),
        )


def layout_grid_frame(layout: Layout, resolution: float) -> tuple[int, int, tuple[float, float, float]]:
    """(width, height, origin) of the raster of ``layout``; the origin is a multiple of the resolution."""
    xmin, ymin, xmax, ymax = layout.bbox()
    ox = math.floor((xmin - layout.margin_m) / resolution + 1e-9) * resolution
    oy = math.floor((ymin - layout.margin_m) / resolution + 1e-9) * resolution
    width = math.ceil((xmax + layout.margin_m - ox) / resolution - 1e-9)
    height = math.ceil((ymax + layout.margin_m - oy) / resolution - 1e-9)
    return width, height, (round(ox, 9), round(oy, 9), 0.0)


def rasterise(layout: Layout, resolution: float = 0.05) -> GridMap:
    """Ground-truth occupancy grid of a layout (0 free, 100 solid)."""
    width, height, origin = layout_grid_frame(layout, resolution)
    grid = GridMap.filled(width, height, resolution, origin, CellState.OCCUPIED)
    items = tuple(item.shape for item in layout.obstacles)
    for r0, r1 in grid.row_blocks():  # in blocks of rows: bounded memory on a big map
        x, y = _axis_centres(grid, r0, r1)
        free = union_mask(layout.floor, x, y)
        free &= ~union_mask(layout.walls, x, y)
        free &= ~union_mask(items, x, y)
        grid.data[r0:r1][free] = CellState.FREE
    return grid


def _axis_centres(grid: GridMap, r0: int, r1: int) -> tuple[np.ndarray, np.ndarray]:
    """``grid.cell_centres((r0, r1))``, each [r1 - r0, W]; for an axis-aligned grid as read-only
    broadcasts of one row of x and one column of y, which are those values: with the yaw 0 the sine is
    0.0, so each coordinate's other term adds +0.0 (the cell centres lie at positive cell
    coordinates), which leaves it as it is. The full arrays cost ~20 ms a map of 1,500 m^2 at 0.05 m."""
    if grid.origin[2] != 0.0 or grid.offset != (0, 0):
        return grid.cell_centres((r0, r1))
    shape = (r1 - r0, grid.width)
    x, _ = grid.cell_to_world(np.arange(grid.width), np.zeros(grid.width, dtype=np.int64))
    _, y = grid.cell_to_world(np.zeros(r1 - r0, dtype=np.int64), np.arange(r0, r1))
    return np.broadcast_to(x[None, :], shape), np.broadcast_to(y[:, None], shape)


def low_texture_mask(layout: Layout, grid: GridMap) -> np.ndarray:
    """Cells of ``grid`` inside the layout's low-texture regions [H, W] bool."""
    out = np.zeros(grid.data.shape, dtype=bool)
    for r0, r1 in grid.row_blocks():
        x, y = _axis_centres(grid, r0, r1)
        out[r0:r1] = union_mask(layout.low_texture, x, y)
    return out
