"""Coverage against the ground truth (evaluation only: no selector sees it).

``coverage_free`` is counted on the estimated map's own cells: those that are wholly free in the truth
(every truth sample inside them free, ``truth_on_grid``), whose 8 neighbours are too, and reachable from
the start; the share of them the map marks *free*. It decides ``completed``. Two tolerances, both one
map cell: a cell that straddles a wall is rightly occupied, and a wall's place in a SLAM map is only
known to about a cell (pose error 5-8 cm at 0.1 m cells). Counting the truth's finer cells instead
(0.05 m truth under a 0.1 m map) reads 94.6 % on a fully explored two-room world (known 99.3 %) and
caps a perfect map of the AWS house near 95 %: it measures wall thickness (the map IoU reports that),
not exploration. Free space left unknown, or painted as wall more than a cell from any wall, still
counts against it.

``coverage_known``: the truth's reachable free cells whose map cell is anything but unknown (free space
painted as wall counts): the figure reported before, 1-10 points higher with SLAM on.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from scipy import ndimage

from explorl.core.types import CellState, compose_poses
from explorl.slam.metrics import truth_on_grid
from explorl.world.gridmap import GridMap
from explorl.world.world import World


class CoverageMeter:
    def __init__(self, world: World, grid: GridMap, inscribed_m: float | None = None) -> None:
        """``inscribed_m``: the smallest inscribed radius the planner uses (the bare robot radius, its
        last resort); with it, :attr:`beyond_radius_m2` is the part of the reference the planner cannot
        bring the robot to."""
        reach = world.reachable_free(0.0)
        ry, rx = np.nonzero(reach)
        wx, wy = world.truth.cell_to_world(rx, ry)
        inv = world.spawn.inverse().as_array()
        mxy = compose_poses(inv, np.column_stack([wx, wy, np.zeros_like(wx)]))
        cix, ciy = grid.world_to_cell(mxy[:, 0], mxy[:, 1])
        cin = grid.in_bounds(cix, ciy)
        self._ix = np.ascontiguousarray(cix[cin], dtype=np.int64)
        self._iy = np.ascontiguousarray(ciy[cin], dtype=np.int64)
        self.n_reachable = max(len(rx), 1)
        self.reachable_area_m2 = len(rx) * world.truth.resolution**2
        # the reference cells of coverage_free: map cells wholly free in the truth, reachable (centre)
        wholly_free = truth_on_grid(world.truth, grid, world.spawn) == CellState.FREE
        ref = ndimage.binary_erosion(wholly_free, np.ones((3, 3), bool))
        gy, gx = np.nonzero(ref)
        mx, my = grid.cell_to_world(gx, gy)
        wxy = compose_poses(world.spawn.as_array(), np.column_stack([mx, my, np.zeros_like(mx)]))
        tx, ty = world.truth.world_to_cell(wxy[:, 0], wxy[:, 1])
        tin = world.truth.in_bounds(tx, ty)
        keep = np.zeros(len(gx), bool)
        keep[tin] = reach[ty[tin], tx[tin]]
        self._fx = np.ascontiguousarray(gx[keep], dtype=np.int64)
        self._fy = np.ascontiguousarray(gy[keep], dtype=np.int64)
        self.n_reference = max(int(keep.sum()), 1)
        self.beyond_radius_m2 = 0.0
        if inscribed_m is not None:
            near = _within_reach(wholly_free, grid, inscribed_m)
            self.beyond_radius_m2 = float(np.count_nonzero(~near[self._fy, self._fx])) * grid.resolution**2

    def measure(self, grid: GridMap) -> tuple[float, float]:
        """(coverage_free, coverage_known) of the estimated map ``grid`` (same frame and shape as at
        construction)."""
        free, _ = _count(grid.data, self._fy, self._fx)
        _, known = _count(grid.data, self._iy, self._ix)
        return free / self.n_reference, known / self.n_reachable


def _within_reach(free: np.ndarray, grid: GridMap, inscribed_m: float) -> np.ndarray:
    """Cells of ``grid`` within the robot's reach: its configuration space on the truth (free cells
    farther than ``inscribed_m`` from any other cell, the planner's rule) connected to the start (the
    map frame's origin), widened by the inscribed radius and a cell (what the body covers)."""
    res = grid.resolution
    cspace = ndimage.distance_transform_edt(free) * res > inscribed_m
    labels, n = ndimage.label(cspace)
    if n == 0:
        return np.zeros_like(free)
    cell = grid.cell_index(0.0, 0.0)
    lab = 0 if cell is None else int(labels[cell[1], cell[0]])
    if lab == 0:  # the start sits in the inscribed band: the nearest configuration-space cell's part
        _, (iy, ix) = ndimage.distance_transform_edt(~cspace, return_indices=True)
        cx, cy = (0, 0) if cell is None else cell
        lab = int(labels[iy[cy, cx], ix[cy, cx]])
    return ndimage.distance_transform_edt(labels != lab) * res <= inscribed_m + res


@nb.njit(cache=True, nogil=True)
def _count(data: np.ndarray, iy: np.ndarray, ix: np.ndarray) -> tuple[int, int]:
    free = 0
    known = 0
    for k in range(iy.shape[0]):
        v = data[iy[k], ix[k]]
        if v != -1:
            known += 1
            if v == 0:
                free += 1
    return free, known
