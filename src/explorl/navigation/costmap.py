"""A move_base-style global costmap from the estimated occupancy grid and the latest lidar scan.

Values follow costmap_2d: 254 lethal (an obstacle cell), 253 inscribed (within the robot radius plus a
padding of one), then an exponential decay to 0 at robot radius + inflation radius (0.15 + 0.16 m by
default). Obstacle points are the lidar's hits and the contact points where the robot got stuck (a
bumper layer).
Unknown cells keep their unknown flag: the planner may cross them, as navfn does with
``allow_unknown``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from explorl.core.types import CellState
from explorl.world.gridmap import GridMap

LETHAL = 254
INSCRIBED = 253


@dataclass(frozen=True)
class CostmapConfig:
    robot_radius_m: float = 0.15
    """inscribed radius [m]"""
    inflation_radius_m: float = 0.16
    """inflation beyond the robot radius [m] (the original's 0.16 m)"""
    cost_scaling_factor: float = 10.0
    """costmap_2d's exponential decay rate [1/m]"""
    footprint_padding_m: float = 0.05
    """added to the robot radius for the inscribed zone [m]: distances are measured between cell centres,
    which can overstate the true clearance by up to half a cell diagonal (0.07 m at 0.1 m cells)"""


@dataclass(eq=False)
class Costmap:
    grid: GridMap
    """the map the costmap was built on (frame, resolution)"""
    cost: np.ndarray
    """uint8 [H, W]"""
    unknown: np.ndarray
    """bool [H, W]"""
    clearance_m: np.ndarray
    """distance from each cell centre to the nearest obstacle cell centre [m], exact up to the inflation's
    reach (all that the costs and the planner's escape read) and inf from a cell or so beyond it"""

    def value_at(self, x: float, y: float) -> int:
        cell = self.grid.cell_index(x, y)
        return LETHAL if cell is None else int(self.cost[cell[1], cell[0]])


@nb.njit(cache=True, nogil=True)
def _near_squares(obstacle: np.ndarray, cap: int) -> np.ndarray:
    """Squared distance [cells^2] from each cell centre to the nearest ``obstacle`` cell centre where
    it is at most ``cap`` cells, ``cap * cap + 1`` farther: each obstacle cell stamps the disc of radius
    ``cap`` around it (the same values as scipy's exact EDT, squared, below the cap), in time
    proportional to the obstacles rather than the map (the EDT's several whole-map passes were most
    of a costmap's cost; :func:`~explorl.world.gridmap.distance_below` bounds the EDT's memory, not
    its time)."""
    h, w = obstacle.shape
    cap2 = cap * cap
    d2 = np.full((h, w), cap2 + 1, dtype=np.int32)
    for y in range(h):
        for x in range(w):
            if not obstacle[y, x]:
                continue
            for dy in range(max(-cap, -y), min(cap, h - 1 - y) + 1):
                for dx in range(max(-cap, -x), min(cap, w - 1 - x) + 1):
                    q = dx * dx + dy * dy
                    if q < d2[y + dy, x + dx]:
                        d2[y + dy, x + dx] = q
    return d2


@nb.njit(cache=True, nogil=True)
def _square_distances(cap: int, resolution: float) -> np.ndarray:
    """The distance [m] of every squared distance 0..``cap * cap`` [cells^2], inf for ``cap * cap + 1``."""
    cap2 = cap * cap
    out = np.empty(cap2 + 2, dtype=np.float64)
    for q in range(cap2 + 1):
        out[q] = math.sqrt(q) * resolution
    out[cap2 + 1] = np.inf
    return out


@nb.njit(cache=True, nogil=True)
def _look_up(d2: np.ndarray, dist_of: np.ndarray, cost_of: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distance [m] and cost of every cell from its squared distance, by table."""
    h, w = d2.shape
    dist = np.empty((h, w), dtype=np.float64)
    cost = np.empty((h, w), dtype=np.uint8)
    for y in range(h):
        for x in range(w):
            q = d2[y, x]
            dist[y, x] = dist_of[q]
            cost[y, x] = cost_of[q]
    return dist, cost


def _cost_of_distance(dist: np.ndarray, c: CostmapConfig) -> np.ndarray:
    """costmap_2d's cost of each distance [m] to the nearest obstacle cell: lethal on it (0), inscribed
    within the robot radius and padding, then the exponential decay to 0 beyond the inflation."""
    inscribed = c.robot_radius_m + c.footprint_padding_m
    cost = np.zeros(dist.shape, dtype=np.uint8)
    band = (dist > inscribed) & (dist <= c.robot_radius_m + c.inflation_radius_m)
    cost[band] = np.clip(252.0 * np.exp(-c.cost_scaling_factor * (dist[band] - inscribed)), 1, 252).astype(
        np.uint8
    )
    cost[dist <= inscribed] = INSCRIBED
    cost[dist == 0.0] = LETHAL  # an obstacle cell, the only one at distance 0
    return cost


@functools.lru_cache(maxsize=16)
def _tables(c: CostmapConfig, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The distance and cost tables of a configuration and resolution, built once (read-only)."""
    dist_of = _square_distances(reach_cells(c, resolution), resolution)
    cost_of = _cost_of_distance(dist_of, c)
    dist_of.flags.writeable = cost_of.flags.writeable = False
    return dist_of, cost_of


def reach_cells(config: CostmapConfig, resolution: float) -> int:
    """How far an obstacle cell's influence reaches [cells]: a cell's cost and clearance depend only on
    the cells within this many of it (Chebyshev), so a costmap built on a window is exact in the window
    shrunk by it."""
    inscribed = config.robot_radius_m + config.footprint_padding_m
    reach = max(config.robot_radius_m + config.inflation_radius_m, inscribed)
    return math.floor(reach / resolution) + 1


def build_costmap(
    grid: GridMap, obstacles_xy: np.ndarray | None = None, config: CostmapConfig | None = None
) -> Costmap:
    """Costmap of ``grid``'s occupied cells plus obstacle points ``obstacles_xy`` [N, 2] (same frame)."""
    c = config or CostmapConfig()
    obstacle = grid.data == CellState.OCCUPIED
    if obstacles_xy is not None and len(obstacles_xy):
        ix, iy = grid.world_to_cell(obstacles_xy[:, 0], obstacles_xy[:, 1])
        ok = grid.in_bounds(ix, iy)
        obstacle = obstacle.copy()
        obstacle[iy[ok], ix[ok]] = True
    # every cell's distance and cost follow from its squared distance in cells, so both come from
    # tables over the few squares within the reach (the same values as computing them cell by cell)
    cap = reach_cells(c, grid.resolution)
    dist_of, cost_of = _tables(c, grid.resolution)
    dist, cost = _look_up(_near_squares(obstacle, cap), dist_of, cost_of)
    return Costmap(grid, cost, grid.data == CellState.UNKNOWN, dist)


def window_margin_m(costmap: CostmapConfig, disc_m: float) -> float:
    """The unknown margin a windowed decision or replan needs around the known cells and points: the
    inflation (so the window's border cells cost nothing and no path gains by leaving it), plus the
    largest disc a frontier's figures count in (frontier cells lie a cell beyond the known ones);
    :func:`~explorl.world.gridmap.known_window` adds two cells of slack."""
    return costmap.robot_radius_m + costmap.footprint_padding_m + costmap.inflation_radius_m + disc_m
