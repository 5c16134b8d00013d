"""Global planning on a costmap: Dijkstra / A* over 8-connected cells (numba), unknown space allowed.

Step cost = step length x (1 + 3 x cost / 252) for inflated cells; inscribed and lethal cells are
impassable, as in navfn, except inscribed cells within ``escape_m`` of the start (cost x
``inscribed_factor``), so a robot whose estimate puts it inside the inflation can still get out. The
escape only leads outward: a step into an inscribed cell must not bring the path closer to the nearest
obstacle (clearance non-decreasing), so it cannot cut through the halo of an obstacle next to the
robot (a bumper contact, a box corner) and drive into it again.
One Dijkstra from the robot gives the path length to every candidate at once; A* (Euclidean
heuristic, admissible) replans a single goal.

The searches themselves are the compiled kernels of :mod:`explorl.navigation.grid_search`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from explorl.navigation.costmap import INSCRIBED, LETHAL, Costmap, CostmapConfig, build_costmap, reach_cells
from explorl.navigation.grid_search import _dijkstra, _search, _trace_path, _walled_off
from explorl.world.frame_kernels import geometry
from explorl.world.gridmap import GridMap

_SQRT2 = math.sqrt(2.0)
_NO_TARGETS = np.zeros(0, dtype=np.int64)


MAX_RING = 256
"""the most buckets the Dijkstra's ring may have (an ``inscribed_factor`` up to ~180); above, it uses
the heap"""


def _bucket_cap(h: int, w: int) -> int:
    """The Dijkstra's first bucket size for an ``h`` x ``w`` grid: a bucket holds about a ring of cells
    round the start, one cell wide (a search that needs more retries with 4 times as many)."""
    return 8 * (h + w) + 64


class Planner:
    """Plans on one costmap; ``from_robot`` keeps the Dijkstra tree for many goals."""

    def __init__(self, costmap: Costmap, inscribed_factor: float = 20.0, escape_m: float = 0.3):
        if not inscribed_factor >= 1.0:
            raise ValueError(f"Planner: inscribed_factor {inscribed_factor} < 1 (a step must cost >= 1 cell)")
        self.costmap = costmap
        self.inscribed_factor = inscribed_factor
        self._escape2 = (escape_m / costmap.grid.resolution) ** 2
        self._geo = geometry(costmap.grid)
        """the costmap's frame as the path trace takes it (built once, not per path)"""
        h, w = costmap.cost.shape
        self.dist = np.empty((h, w), dtype=np.float64)
        self.parent = np.empty((h, w), dtype=np.int64)
        self._start: int | None = None
        self.complete = True
        """False after a Dijkstra that stopped at its targets (:meth:`from_robot`)"""
        self.settled_to = math.inf
        """after a Dijkstra that stopped at its targets, the largest distance it settled [cells] (every
        cell nearer has its final distance, every cell farther is untouched by it); inf otherwise"""
        self.searched_from: tuple[float, float] | None = None
        """the start of the Dijkstra the planner holds (None: none, or its start was off the map)"""
        self._clear = np.ascontiguousarray(costmap.clearance_m, dtype=np.float64)
        most = max(inscribed_factor, 4.0) * _SQRT2  # the dearest step
        self._ring = 1 << max(3, math.ceil(most) + 1).bit_length()
        """slots of the Dijkstra's bucket ring: a power of 2 above the dearest step + 1"""

    def _cell(self, x: float, y: float) -> int | None:
        cell = self.costmap.grid.cell_index(x, y)
        return None if cell is None else cell[1] * self.costmap.grid.width + cell[0]

    def from_robot(self, x: float, y: float, targets: np.ndarray | None = None) -> bool:
        """Dijkstra from (x, y) over the whole map; False if the start is off the map.

        With ``targets`` (points [N, 2]) the search may stop once the cell of every target on the map is
        settled (:attr:`complete` is then False): :meth:`cost_to` and :meth:`path_to` give those targets
        exactly what the whole search gives them, and every cell nearer than the farthest target its
        distance too, while farther cells may read inf. A target that cannot be reached makes the
        search run to the end.
        """
        s = self._cell(x, y)
        if s is None:
            self.dist.fill(np.inf)
            self._start, self.complete, self.searched_from = None, True, None
            self.settled_to = math.inf
            return False
        self._start, self.searched_from = s, (x, y)
        cells = _NO_TARGETS
        if targets is not None:
            g = self.costmap.grid
            ix, iy = g.world_to_cell(targets[:, 0], targets[:, 1])
            ok = g.in_bounds(ix, iy)
            cells = np.ascontiguousarray(iy[ok] * g.width + ix[ok], dtype=np.int64)
        args = (
            self.costmap.cost,
            s,
            self.inscribed_factor,
            self._escape2,
            self._clear,
            self.dist,
            self.parent,
        )
        if self._ring > MAX_RING:  # steps so dear that a ring of buckets would not pay: the heap
            done = _search(args[0], s, -1, *args[2:], cells)
        else:
            cap = _bucket_cap(*self.costmap.cost.shape)
            while (done := _dijkstra(*args, cells, self._ring, cap)) < 0:
                cap *= 4
        self.complete = done != 2
        self.settled_to = math.inf if self.complete else float(self.dist.flat[cells].max())
        return True

    def cost_to(self, points: np.ndarray) -> np.ndarray:
        """Path cost [m-equivalent] from the Dijkstra start to each point [N, 2] (inf = unreachable)."""
        g = self.costmap.grid
        ix, iy = g.world_to_cell(points[:, 0], points[:, 1])
        ok = g.in_bounds(ix, iy)
        out = np.full(len(points), np.inf)
        out[ok] = self.dist[iy[ok], ix[ok]] * g.resolution
        return out

    def path_to(self, x: float, y: float) -> np.ndarray | None:
        """Cell-centre path [M, 2] from the Dijkstra start to (x, y), or None if unreachable."""
        goal = self._cell(x, y)
        if goal is None or self._start is None or not math.isfinite(self.dist.flat[goal]):
            return None
        return self._trace(goal)

    def plan(self, start: tuple[float, float], goal: tuple[float, float]) -> np.ndarray | None:
        """A* from ``start`` to ``goal``; a path [M, 2] or None."""
        s = self._cell(*start)
        gcell = self._cell(*goal)
        if s is None or gcell is None:
            return None
        self._start, self.searched_from = None, None  # A* overwrites the Dijkstra tree
        if not _search(
            self.costmap.cost,
            s,
            gcell,
            self.inscribed_factor,
            self._escape2,
            self._clear,
            self.dist,
            self.parent,
            _NO_TARGETS,
        ):
            return None
        self._start = s
        return self._trace(gcell)

    def plan_near(
        self, start: tuple[float, float], goal: tuple[float, float], tolerance_m: float
    ) -> np.ndarray | None:
        """:meth:`plan`, and when that finds no path because ``goal``'s own cell became inscribed or
        lethal, a path to the reachable cell within ``tolerance_m`` of it that lies nearest to it (ties:
        the shorter path, then the lower cell index), as navfn's ``default_tolerance`` does; None when
        there is none."""
        value = self.costmap.value_at(*goal)
        if self._unenterable(start, goal, value):  # what the A* would end with, after every cell
            path, self._start, self.searched_from = None, None, None
        else:
            path = self.plan(start, goal)
        if path is not None or tolerance_m <= 0 or value < INSCRIBED:
            return path
        near = self._near_cells(goal, tolerance_m)
        if near is None:
            return None
        yy, xx, d2, ok = near
        if not ok.any():
            return None
        # one Dijkstra, stopped once every admissible cell within the tolerance is settled
        g = self.costmap.grid
        cx, cy = g.cell_to_world(xx[ok], yy[ok])
        self.from_robot(*start, np.column_stack([cx, cy]))
        dist = self.dist[yy, xx]
        ok &= np.isfinite(dist)
        if not ok.any():
            return None
        idx = (yy * g.width + xx)[ok]
        best = np.lexsort((idx, dist[ok], d2[ok]))[0]
        return self._trace(int(idx[best]))

    def _near_cells(
        self, goal: tuple[float, float], tolerance_m: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """The cells :meth:`plan_near`'s tolerance may end on: the square round ``goal``'s cell (rows,
        columns, squared distances to it) and which of them are admissible (not inscribed, within the
        tolerance); None when the goal is off the map."""
        g = self.costmap.grid
        cell = g.cell_index(*goal)
        if cell is None:
            return None
        r = math.floor(tolerance_m / g.resolution)
        x0, y0 = max(cell[0] - r, 0), max(cell[1] - r, 0)
        x1, y1 = min(cell[0] + r + 1, g.width), min(cell[1] + r + 1, g.height)
        yy, xx = np.mgrid[y0:y1, x0:x1]
        d2 = (xx - cell[0]) ** 2 + (yy - cell[1]) ** 2
        ok = (self.costmap.cost[y0:y1, x0:x1] < INSCRIBED) & (d2 <= r * r)
        return yy, xx, d2, ok

    def walled_off(
        self, start: tuple[float, float], goal: tuple[float, float], tolerance_m: float, inner: np.ndarray
    ) -> bool:
        """Whether :meth:`plan_near` finds no path from ``start`` to ``goal`` on every map that has this
        costmap's costs in the cell rectangle ``inner`` (x0, y0, x1, y1) and its one-cell border
        (:func:`~explorl.navigation.grid_search._walled_off`): the goal's cell, and the admissible cells
        of its tolerance when the goal's own is inscribed, can be reached only from cells inside
        ``inner``, and not from the start. False proves nothing."""
        gcell = self._cell(*goal)
        if gcell is None:
            return False
        targets = [np.array([gcell], dtype=np.int64)]
        if tolerance_m > 0 and self.costmap.value_at(*goal) >= INSCRIBED:
            near = self._near_cells(goal, tolerance_m)
            if near is not None:
                yy, xx, _, ok = near
                targets.append((yy * self.costmap.grid.width + xx)[ok].astype(np.int64))
        return self.walled_off_cells(start, np.concatenate(targets), inner)

    def walled_off_cells(self, start: tuple[float, float], cells: np.ndarray, inner: np.ndarray) -> bool:
        """:meth:`walled_off` for the flat cell indices ``cells``: no search from ``start`` reaches one
        of them on any map with these costs in ``inner`` and its border."""
        s = self._cell(*start)
        if s is None:
            return False
        cells = np.ascontiguousarray(cells, dtype=np.int64)
        return bool(_walled_off(self.costmap.cost, s, self._escape2, self._clear, cells, inner))

    def _unenterable(self, start: tuple[float, float], goal: tuple[float, float], value: int) -> bool:
        """Whether :meth:`plan` finds no path to ``goal`` whatever the map (its cell costs ``value``):
        it is off the map or lethal, or inscribed beyond the start's escape (the search never steps
        onto such a cell)."""
        if value >= LETHAL:
            return True
        if value < INSCRIBED:
            return False
        s, gcell = self._cell(*start), self._cell(*goal)
        if s is None or gcell is None:
            return True
        w = self.costmap.grid.width
        dx, dy = gcell % w - s % w, gcell // w - s // w
        return dx * dx + dy * dy > self._escape2

    def _trace(self, goal: int) -> np.ndarray:
        return _trace_path(self.parent.ravel(), goal, self.costmap.grid.width, self._geo)


def _outside_bound(
    s: tuple[int, int], g: tuple[int, int], box: tuple[int, int, int, int], w: int, h: int
) -> float:
    """A lower bound [cells] of the A* key of every cell of the ``w`` x ``h`` grid outside ``box`` (ix0,
    iy0, ix1, iy1; half-open, holding cells ``s`` and ``g``): a path from ``s`` to a cell ``b`` is never
    shorter than the straight line (every step costs at least its length), so the key, path plus the
    straight line to ``g``, is at least ``|s - b| + |b - g|``, whose least value over the half-plane past
    a side is ``|s - g'|`` for ``g`` mirrored across it. inf when the box is the whole grid."""
    x0, y0, x1, y1 = box
    (sx, sy), (gx, gy) = s, g
    best = math.inf
    if x0 > 0:  # cells at x <= x0 - 1
        best = min(best, math.hypot(sx - (2 * (x0 - 1) - gx), sy - gy))
    if x1 < w:  # cells at x >= x1
        best = min(best, math.hypot(sx - (2 * x1 - gx), sy - gy))
    if y0 > 0:
        best = min(best, math.hypot(sx - gx, sy - (2 * (y0 - 1) - gy)))
    if y1 < h:
        best = min(best, math.hypot(sx - gx, sy - (2 * y1 - gy)))
    return best


class BoxedPlan(NamedTuple):
    """What :func:`plan_boxed` could show from its box."""

    shown: bool
    """``path`` is the whole grid's answer: a path, or None when the goal is walled off in the box"""
    path: np.ndarray | None
    wider: int
    """when the box's path cost more than its box could show: a margin [cells] whose box might show it
    (0: none)"""


def plan_boxed(
    grid: GridMap,
    obstacles_xy: np.ndarray | None,
    config: CostmapConfig,
    start: tuple[float, float],
    goal: tuple[float, float],
    escape_m: float,
    tolerance_m: float,
    grow: float = 0.5,
    min_margin_m: float = 1.0,
    margin_cells: int = 0,
) -> BoxedPlan:
    """``Planner(build_costmap(grid, obstacles_xy, config), escape_m=escape_m).plan_near(start, goal,
    tolerance_m)``, bit for bit, computed on a box round the start and the goal instead of the whole
    grid, when the box can show it (``shown``); else the caller plans on the whole grid.

    The box is the cells of ``start`` and ``goal`` plus a margin of ``grow`` times their distance (at
    least ``min_margin_m``, the tolerance and ``margin_cells``); the costmap is built on it plus the
    obstacles' reach (:func:`~explorl.navigation.costmap.reach_cells`), so every cost and clearance in
    the box is the whole grid's. The whole grid's search settles cells by (key, cell index), and every
    step costs at least its length, so a cell outside the box has an A* key of at least
    :func:`_outside_bound` and a Dijkstra distance of at least its distance from the start. When the
    box's A* path costs less than the first, or the box's Dijkstra to the cells within the tolerance
    stops nearer than the second, the whole grid's search settles the same cells in the same order up
    to there: the same path. When the box has no path, the whole grid has none either if every cell
    the goal (or its tolerance) can be reached from lies inside the box and the start is not one of them
    (:meth:`Planner.walled_off`: a goal in a pocket). On a big map a replan then costs what its path's
    surroundings cost, not what the known map does.
    """
    no = BoxedPlan(False, None, 0)
    s = grid.cell_index(*start)
    g = grid.cell_index(*goal)
    if s is None or g is None:
        return no
    res = grid.resolution
    m = max(math.ceil(min_margin_m / res), math.ceil(grow * math.hypot(s[0] - g[0], s[1] - g[1])))
    m = max(m, math.floor(tolerance_m / res) + 2, margin_cells)  # the tolerance's cells lie in the box
    w, h = grid.width, grid.height
    box = (
        max(min(s[0], g[0]) - m, 0),
        max(min(s[1], g[1]) - m, 0),
        min(max(s[0], g[0]) + m + 1, w),
        min(max(s[1], g[1]) + m + 1, h),
    )
    if 2 * (box[2] - box[0]) * (box[3] - box[1]) > w * h:
        return no  # most of the grid: nothing to gain
    ring = reach_cells(config, res) + 1
    x0, y0 = max(box[0] - ring, 0), max(box[1] - ring, 0)
    sub = grid.window(x0, y0, min(box[2] + ring, w), min(box[3] + ring, h))
    planner = Planner(build_costmap(sub, obstacles_xy, config), escape_m=escape_m)
    path = planner.plan_near(start, goal, tolerance_m)
    # the box's cells whose neighbours all lie in the box: one in from every side but the grid's edge
    inner = np.array(
        [
            box[0] - x0 + (box[0] > 0),
            box[1] - y0 + (box[1] > 0),
            box[2] - x0 - (box[2] < w),
            box[3] - y0 - (box[3] < h),
        ],
        dtype=np.int64,
    )
    if path is None:
        return BoxedPlan(True, None, 0) if planner.walled_off(start, goal, tolerance_m, inner) else no
    if planner.searched_from is None:  # the A* found it
        cost = float(planner.dist[g[1] - y0, g[0] - x0])
        bound = _outside_bound(s, g, box, w, h)
        need = math.ceil(cost / 2) + 1  # a margin m puts every side's bound at >= 2 (m + 1) cells
    else:  # the Dijkstra to the cells within the tolerance, stopped once it settled them all
        if not planner._unenterable(start, goal, planner.costmap.value_at(*goal)) and not planner.walled_off(
            start, goal, 0.0, inner
        ):
            return no  # the whole grid's A* might have found a way in round the box
        cost = planner.settled_to
        if not math.isfinite(cost):
            # the Dijkstra ran to its end. The tolerance's cells it reached have their distances. One it
            # did not reach is at least the bound away on the whole grid (its path leaves the box), so it
            # is chosen over them only when nearer the goal: such cells must be walled off
            near = planner._near_cells(goal, tolerance_m)
            assert near is not None  # the goal is on the box's grid
            yy, xx, d2, ok = near
            dist = planner.dist[yy, xx]
            reached = ok & np.isfinite(dist)
            left = ok & ~reached & (d2 < d2[reached].min())
            if left.any() and not planner.walled_off_cells(start, (yy * sub.width + xx)[left], inner):
                return no
            cost = float(dist[reached].max())
        bound = min(
            s[0] - box[0] + 1 if box[0] > 0 else math.inf,
            box[2] - s[0] if box[2] < w else math.inf,
            s[1] - box[1] + 1 if box[1] > 0 else math.inf,
            box[3] - s[1] if box[3] < h else math.inf,
        )
        # a margin m puts every side's bound at >= m + 1 cells (cost is inf after a whole search)
        need = math.ceil(cost) + 1 if math.isfinite(cost) else 0
    # the margin covers the keys' rounding (relative ~1e-15 a step)
    if cost < bound - 1e-9 * max(bound, 1.0):
        return BoxedPlan(True, path, 0)
    return BoxedPlan(False, None, need if need > m else 0)


def path_length(path: np.ndarray) -> float:
    if path is None or len(path) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(path, axis=0).T)))


__all__ = ["INSCRIBED", "LETHAL", "BoxedPlan", "Planner", "path_length", "plan_boxed"]
