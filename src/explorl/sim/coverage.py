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

from explorl.core.memory import trim
from explorl.core.types import CellState, compose_poses
from explorl.slam.metrics import truth_on_grid
from explorl.world.gridmap import GridMap, distance_below
from explorl.world.world import World


class CoverageMeter:
    def __init__(self, world: World, grid: GridMap, inscribed_m: float | None = None) -> None:
        """``inscribed_m``: the smallest inscribed radius the planner uses (the bare robot radius, its
        last resort); with it, :attr:`beyond_radius_m2` is the part of the reference the planner cannot
        bring the robot to."""
        reach = world.reachable_free(0.0)
        n_reach = int(np.count_nonzero(reach))
        self.n_reachable = max(n_reach, 1)
        self.reachable_area_m2 = n_reach * world.truth.resolution**2
        # coverage_known's reference: each map cell weighted by the reachable truth cells whose centre it
        # holds, accumulated over blocks of truth rows (per-cell coordinates of a big world are GBs)
        inv = world.spawn.inverse().as_array()
        weights = np.zeros(grid.height * grid.width, dtype=np.int32)
        for r0, r1 in world.truth.row_blocks(1 << 18):
            ry, rx = np.nonzero(reach[r0:r1])
            wx, wy = world.truth.cell_to_world(rx, ry + r0)
            mxy = compose_poses(inv, np.column_stack([wx, wy, np.zeros_like(wx)]))
            cix, ciy = grid.world_to_cell(mxy[:, 0], mxy[:, 1])
            cin = grid.in_bounds(cix, ciy)
            cells, counts = np.unique(ciy[cin] * grid.width + cix[cin], return_counts=True)
            weights[cells] += counts.astype(np.int32)
        flat = np.flatnonzero(weights)
        self._known_ref = _Cells(flat // grid.width, flat % grid.width, weights[flat], grid.height)
        del weights, flat
        trim()
        # the reference cells of coverage_free: map cells wholly free in the truth, reachable (centre)
        wholly_free = truth_on_grid(world.truth, grid, world.spawn) == CellState.FREE
        ref = ndimage.binary_erosion(wholly_free, np.ones((3, 3), bool))
        spawn = world.spawn.as_array()
        for r0, r1 in grid.row_blocks(1 << 18):
            gy, gx = np.nonzero(ref[r0:r1])
            gy += r0
            mx, my = grid.cell_to_world(gx, gy)
            wxy = compose_poses(spawn, np.column_stack([mx, my, np.zeros_like(mx)]))
            tx, ty = world.truth.world_to_cell(wxy[:, 0], wxy[:, 1])
            tin = world.truth.in_bounds(tx, ty)
            keep = np.zeros(len(gx), bool)
            keep[tin] = reach[ty[tin], tx[tin]]
            ref[gy[~keep], gx[~keep]] = False
        del reach
        fy, fx = np.nonzero(ref)  # row-major
        self._free_ref = _Cells(fy, fx, None, grid.height)
        del fy, fx, ref
        self.n_reference = max(len(self._free_ref.ix), 1)
        self._measured = False
        self.beyond_radius_m2 = 0.0
        if inscribed_m is not None:
            near = _within_reach(wholly_free, grid, inscribed_m)
            out = np.count_nonzero(~near[self._free_ref.iy, self._free_ref.ix])
            self.beyond_radius_m2 = float(out) * grid.resolution**2

    def measure(self, grid: GridMap, rows: tuple[int, int] | None = None) -> tuple[float, float]:
        """(coverage_free, coverage_known) of the estimated map ``grid`` (same frame and shape as at
        construction). ``rows`` [r0, r1): the only rows whose cells may have changed since the previous
        call (the occupancy grid's :meth:`~explorl.slam.occupancy.OccupancyGrid.changed_rows`); the
        others keep their counts. None (and the first call) counts every row."""
        if rows is None or not self._measured:
            rows = (0, grid.height)
        self._measured = True
        box = grid.known_bounds() or (0, 0, 0, 0)
        free = self._free_ref.update(grid.data, box, rows)[0]
        known = self._known_ref.update(grid.data, box, rows)[1]
        return free / self.n_reference, known / self.n_reachable


class _Cells:
    """Weighted map cells sorted row-major, with each row's start and each row's (free, known) count: an
    update recounts only the rows it is told changed, and in them only the columns of the map's known
    box (every cell outside it is unknown), so it costs what changed, not what the map holds."""

    def __init__(self, iy: np.ndarray, ix: np.ndarray, weight: np.ndarray | None, height: int) -> None:
        """``iy``, ``ix`` sorted row-major (as ``np.nonzero`` gives them); ``weight`` None: 1 each."""
        self.ix = np.ascontiguousarray(ix, dtype=np.int32)
        self.weight = np.ones(1 if weight is None else len(weight), dtype=np.int32)
        if weight is not None:
            self.weight[:] = weight
        self.row_start = np.searchsorted(iy, np.arange(height + 1)).astype(np.int64)
        self.row_counts = np.zeros((height, 2), dtype=np.int64)
        """(free, known) weight of each row's cells at the last update"""
        self.totals = np.zeros(2, dtype=np.int64)

    @property
    def iy(self) -> np.ndarray:
        """Each cell's row (the rows are implied by ``row_start``; built on request)."""
        return np.repeat(np.arange(len(self.row_start) - 1, dtype=np.int32), np.diff(self.row_start))

    def update(self, data: np.ndarray, box: tuple[int, int, int, int], rows: tuple[int, int]) -> np.ndarray:
        """Recount rows [r0, r1) of ``data`` within the known ``box`` (ix0, iy0, ix1, iy1); the (free,
        known) totals of every row."""
        x0, y0, x1, y1 = box
        r0, r1 = max(rows[0], 0), min(rows[1], len(self.row_counts))
        _recount(
            data, self.ix, self.weight, self.row_start, x0, y0, x1, y1, r0, r1, self.row_counts, self.totals
        )
        return self.totals


def _within_reach(free: np.ndarray, grid: GridMap, inscribed_m: float) -> np.ndarray:
    """Cells of ``grid`` within the robot's reach: its configuration space on the truth (free cells
    farther than ``inscribed_m`` from any other cell, the planner's rule) connected to the start (the
    map frame's origin), widened by the inscribed radius and a cell (what the body covers)."""
    res = grid.resolution
    cspace = distance_below(free, res, inscribed_m + res, above=inscribed_m)  # exact: the cap lies above
    labels, n = ndimage.label(cspace)
    if n == 0:
        return np.zeros_like(free)
    cell = grid.cell_index(0.0, 0.0)
    lab = 0 if cell is None else int(labels[cell[1], cell[0]])
    if lab == 0:  # the start sits in the inscribed band: the nearest configuration-space cell's part
        _, (iy, ix) = ndimage.distance_transform_edt(~cspace, return_indices=True)
        cx, cy = (0, 0) if cell is None else cell
        lab = int(labels[iy[cy, cx], ix[cy, cx]])
    return ~distance_below(labels != lab, res, inscribed_m + 2 * res, above=inscribed_m + res)


@nb.njit(cache=True, nogil=True)
def _recount(
    data: np.ndarray,
    ix: np.ndarray,
    weight: np.ndarray,
    row_start: np.ndarray,
    x0: int,
    y0: int,
    x1: int,
    y1: int,
    r0: int,
    r1: int,
    row_counts: np.ndarray,
    totals: np.ndarray,
) -> None:
    for r in range(r0, r1):
        free = 0
        known = 0
        a = row_start[r]
        b = row_start[r + 1]
        if y0 <= r < y1 and a < b and x0 < x1:
            lo = a + np.searchsorted(ix[a:b], x0)
            hi = a + np.searchsorted(ix[a:b], x1)
            for k in range(lo, hi):
                v = data[r, ix[k]]
                if v != -1:
                    wk = weight[k] if weight.shape[0] > 1 else weight[0]
                    known += wk
                    if v == 0:
                        free += wk
        totals[0] += free - row_counts[r, 0]
        totals[1] += known - row_counts[r, 1]
        row_counts[r, 0] = free
        row_counts[r, 1] = known
