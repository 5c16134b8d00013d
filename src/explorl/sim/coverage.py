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
from explorl.core.types import CellState, Pose2
from explorl.slam.metrics import truth_on_grid
from explorl.world.frame_kernels import count_centres, geometry, keep_centres_in, pose_rotation
from explorl.world.gridmap import GridMap, distance_below
from explorl.world.world import World, flood_fill


class CoverageMeter:
    def __init__(
        self, world: World, grid: GridMap, inscribed_m: float | None = None, frame: Pose2 | None = None
    ) -> None:
        """``inscribed_m``: the smallest inscribed radius the planner uses (the bare robot radius, its
        last resort); with it, :attr:`beyond_radius_m2` is the part of the reference the planner cannot
        bring the robot to. ``frame``: the map frame's pose in the world, if not the start pose (the
        rule): e.g. the one that best fits the SLAM's trajectory to the truth, to ask how much of a
        shortfall is the frame's own offset."""
        frame = world.spawn if frame is None else frame
        reach = world.reachable_free(0.0)
        n_reach = int(np.count_nonzero(reach))
        # the reachable truth kept as bits while the references are built (8x less than a bool array:
        # on a 4000 x 4000-cell map the bool truth was 64 MB held through both passes)
        tw = reach.shape[1]
        packed = np.packbits(reach, axis=1)
        del reach
        trim()
        self.n_reachable = max(n_reach, 1)
        self.reachable_area_m2 = n_reach * world.truth.resolution**2
        # coverage_known's reference: each map cell weighted by the reachable truth cells whose centre it
        # holds (compiled: no per-cell coordinates, which are GBs on a big world)
        inv = frame.inverse().as_array()
        per_cell = (grid.resolution / world.truth.resolution + 2) ** 2  # more than a map cell can hold
        wtype = np.uint8 if per_cell < 1 << 8 else np.uint16 if per_cell < 1 << 16 else np.int32
        weights = np.zeros((grid.height, grid.width), dtype=wtype)
        tgeo, ggeo = geometry(world.truth), geometry(grid)
        count_centres(packed, tw, tgeo, pose_rotation(*inv), ggeo, weights)
        self._known_ref = _Cells.from_dense(weights)
        self._width = grid.width
        del weights
        trim()  # the dense weights
        # the reference cells of coverage_free: map cells wholly free in the truth, reachable (centre)
        wholly_free = truth_on_grid(world.truth, grid, frame) == CellState.FREE
        ref = ndimage.binary_erosion(wholly_free, np.ones((3, 3), bool))
        keep_centres_in(ref, ggeo, pose_rotation(*frame.as_array()), packed, tw, tgeo)
        del packed
        trim()  # the truth-sized reachability, before the references' last pass
        self._free_ref = _Cells.from_dense(ref)
        del ref
        trim()
        self.n_reference = max(self._free_ref.n, 1)
        self._measured = False
        self.beyond_radius_m2 = 0.0
        if inscribed_m is not None:
            near = _within_reach(wholly_free, grid, inscribed_m)
            out = self._free_ref.n - self._free_ref.count_in(near)
            self.beyond_radius_m2 = float(out) * grid.resolution**2
            del near
        del wholly_free
        trim()  # the map-sized masks of the reach test (a big map's peak was its last 30 MB)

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

    def reference_share(self, grid: GridMap, x: float, y: float, radius_m: float) -> float | None:
        """The share of ``grid``'s unknown cells within ``radius_m`` of (x, y) (map frame; cells whose
        centre lies in the disc about the point's cell) that are ``coverage_free``'s reference cells
        (wholly free in the truth with their 8 neighbours, reachable from the start); None when none is
        unknown. A diagnosis of the goals a selector chose: near 0 for a frontier in front of a wall face
        the lidar never hit, whose unknown cells are solid in the truth, straddle its walls or lie
        outside it, so that mapping them adds nothing to ``coverage_free``. ``grid`` has the frame and
        shape it had at construction."""
        ref = self._free_ref
        if grid.data.shape != (len(ref.row_start) - 1, self._width):
            raise ValueError(f"reference_share: a {grid.data.shape} grid, the meter's is another")
        ix, iy = grid.world_to_cell(x, y)
        rc = max(1, round(radius_m / grid.resolution))
        unknown, real = _disc_share(grid.data, ref.row_start, ref.ix, int(ix), int(iy), rc)
        return real / unknown if unknown else None


class _Cells:
    """Weighted map cells sorted row-major, with each row's start and each row's (free, known) count: an
    update recounts only the rows it is told changed, and in them only the columns of the map's known
    box (every cell outside it is unknown), so it costs what changed, not what the map holds."""

    def __init__(self, row_start: np.ndarray, ix: np.ndarray, weight: np.ndarray) -> None:
        """``row_start`` [H + 1]: where each row's cells begin in ``ix`` (their columns, ascending);
        ``weight`` per cell, or one weight for all."""
        self.row_start = row_start
        self.ix = ix
        self.weight = weight
        self.row_counts = np.zeros((len(row_start) - 1, 2), dtype=np.int64)
        """(free, known) weight of each row's cells at the last update"""
        self.totals = np.zeros(2, dtype=np.int64)

    @classmethod
    def from_dense(cls, values: np.ndarray) -> _Cells:
        """The nonzero cells of a 2-D array, row-major, each weighted by its value (a bool array: 1
        each), in the smallest dtypes that hold them: a column in 2 bytes below 65,536 columns, a
        weight in a byte below 256 (a big map holds tens of millions of reference cells)."""
        h, w = values.shape
        row_start = np.zeros(h + 1, dtype=np.int64)
        _row_nonzero(values, row_start)
        ix = np.empty(int(row_start[-1]), dtype=np.uint16 if w <= 1 << 16 else np.int32)
        if values.dtype == np.bool_:
            weight = np.ones(1, dtype=np.uint8)
            _fill_cells(values, row_start, ix, weight, False)
        else:
            top = int(values.max(initial=0))
            wtype = np.uint8 if top < 1 << 8 else np.uint16 if top < 1 << 16 else np.int32
            weight = np.empty(len(ix), dtype=wtype)
            _fill_cells(values, row_start, ix, weight, True)
        return cls(row_start, ix, weight)

    @property
    def n(self) -> int:
        return len(self.ix)

    def count_in(self, mask: np.ndarray) -> int:
        """How many of the cells ``mask`` holds True."""
        return int(_count_in(mask, self.row_start, self.ix))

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
    blocks = 1 << 18  # cells per EDT block: a big map's temporaries stay a few MB
    cspace = distance_below(free, res, inscribed_m + res, blocks, above=inscribed_m)  # exact: cap above
    cell = grid.cell_index(0.0, 0.0)
    cx, cy = (0, 0) if cell is None else cell
    if not cspace[cy, cx]:  # the start is in the inscribed band: the nearest configuration-space cell's part
        near = _nearest_true(cspace, cx, cy)
        if near is None:
            return np.zeros_like(free)
        cx, cy = near
    outside = ~flood_fill(cspace, cx, cy)  # 4-connected, as ndimage.label's default
    del cspace
    far = distance_below(outside, res, inscribed_m + 2 * res, blocks, above=inscribed_m + res)
    del outside
    return np.logical_not(far, out=far)


def _nearest_true(mask: np.ndarray, x: int, y: int) -> tuple[int, int] | None:
    """(ix, iy) of the True cell of ``mask`` nearest to cell (x, y) (ties: the first in row-major
    order), searched in growing windows: one whose nearest hit lies within its half-width holds the
    nearest of the whole mask. None if the mask has no True cell."""
    h, w = mask.shape
    half = 16
    while True:
        x0, y0, x1, y1 = max(x - half, 0), max(y - half, 0), min(x + half + 1, w), min(y + half + 1, h)
        iy, ix = np.nonzero(mask[y0:y1, x0:x1])
        whole = x0 == 0 and y0 == 0 and x1 == w and y1 == h
        if len(ix):
            d2 = (ix + x0 - x) ** 2 + (iy + y0 - y) ** 2
            k = int(np.argmin(d2))
            if d2[k] <= half * half or whole:
                return int(ix[k] + x0), int(iy[k] + y0)
        elif whole:
            return None
        half *= 2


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


@nb.njit(cache=True, nogil=True)
def _row_nonzero(values: np.ndarray, row_start: np.ndarray) -> None:
    """``row_start[r + 1]`` = nonzero cells in rows [0, r] of ``values``."""
    h, w = values.shape
    n = 0
    for r in range(h):
        for c in range(w):
            if values[r, c]:
                n += 1
        row_start[r + 1] = n


@nb.njit(cache=True, nogil=True)
def _fill_cells(
    values: np.ndarray, row_start: np.ndarray, ix: np.ndarray, weight: np.ndarray, weighted: bool
) -> None:
    h, w = values.shape
    for r in range(h):
        k = row_start[r]
        for c in range(w):
            if values[r, c]:
                ix[k] = c
                if weighted:
                    weight[k] = values[r, c]
                k += 1


@nb.njit(cache=True, nogil=True)
def _count_in(mask: np.ndarray, row_start: np.ndarray, ix: np.ndarray) -> int:
    n = 0
    for r in range(len(row_start) - 1):
        for k in range(row_start[r], row_start[r + 1]):
            if mask[r, ix[k]]:
                n += 1
    return n


@nb.njit(cache=True, nogil=True)
def _disc_share(
    data: np.ndarray, row_start: np.ndarray, ix: np.ndarray, cx: int, cy: int, rc: int
) -> tuple[int, int]:
    """(unknown cells within ``rc`` cells of (cx, cy), those of them among the reference cells)."""
    h, w = data.shape
    unknown = 0
    real = 0
    for r in range(max(cy - rc, 0), min(cy + rc + 1, h)):
        a = row_start[r]
        b = row_start[r + 1]
        for c in range(max(cx - rc, 0), min(cx + rc + 1, w)):
            if (r - cy) ** 2 + (c - cx) ** 2 > rc * rc or data[r, c] != -1:
                continue
            unknown += 1
            if a < b:
                k = a + np.searchsorted(ix[a:b], c)
                if k < b and ix[k] == c:
                    real += 1
    return unknown, real
