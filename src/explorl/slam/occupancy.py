"""Log-odds occupancy grid built from depth scans at estimated poses (numba kernels).

Per scan, every cell is updated once, by a vote of that scan's beams: a beam *hits* the cell it ends
in (looked up ``hit_offset_m`` beyond the measured range) and *passes* every cell before it; a cell
with more hits than passes gets ``log_odds_hit``, any other touched cell ``log_odds_miss``. The vote
keeps the few beams whose noise ends them short of a wall from marking the free cell in front of it
(with 128 beams, some always do). Beams that return nothing pass their cells up to the maximum range.
The grid is axis-aligned in the map frame.
"""

from __future__ import annotations

import math
import sys

import numba as nb
import numpy as np

from explorl.core.config import OccupancyConfig
from explorl.core.memory import lazy_zeros
from explorl.core.types import CellState
from explorl.world.gridmap import GridMap

_COUNT_BITS = 16
"""a cell's per-scan state: the scan's stamp in the high 32 bits, hits and passes 16 bits each"""
_STAMP_LIMIT = 1 << 31
"""stamps stay below this; the state array is cleared when they would pass it"""


@nb.njit(cache=True, nogil=True)
def _integrate(
    logodds: np.ndarray,
    state: np.ndarray,
    stamp0: int,
    inv_res: float,
    ox: float,
    oy: float,
    poses: np.ndarray,
    angles: np.ndarray,
    ranges: np.ndarray,
    hits: np.ndarray,
    l_hit: float,
    l_miss: float,
    l_min: float,
    l_max: float,
    hit_offset: float,
    hit_weight: float,
    box: np.ndarray,
) -> int:
    """Returns the next stamp; ``box`` (ix0, iy0, ix1, iy1, half-open) grows to every touched cell.

    ``state`` packs what a scan counts in a cell into one int64 (one memory access per visited cell):
    the stamp of the last scan that touched it (high 32 bits), that scan's hits (next 16) and passes
    (low 16); a stamp other than the current scan's reads as zero counts."""
    h, w = logodds.shape
    n_scans = poses.shape[0]
    n_beams = angles.shape[0]
    pass_mask = (1 << _COUNT_BITS) - 1
    one_hit = 1 << _COUNT_BITS
    max_t = 0.0
    for k in range(n_scans):
        for b in range(n_beams):
            if ranges[k, b] > max_t:
                max_t = ranges[k, b]
    touched = np.empty(n_beams * (int(2.0 * (max_t + hit_offset) * inv_res) + 4), dtype=np.int64)
    for k in range(n_scans):
        st = np.int64(stamp0 + k) << 32
        n_touched = 0
        px = (poses[k, 0] - ox) * inv_res
        py = (poses[k, 1] - oy) * inv_res
        yaw = poses[k, 2]
        for b in range(n_beams):
            a = yaw + angles[b]
            dx = math.cos(a)
            dy = math.sin(a)
            is_hit = hits[k, b]
            t_end = (ranges[k, b] + (hit_offset if is_hit else 0.0)) * inv_res
            ix = math.floor(px)
            iy = math.floor(py)
            step_x = 1 if dx > 0 else -1
            step_y = 1 if dy > 0 else -1
            if dx != 0.0:
                t_max_x = ((ix + 1.0 - px) if dx > 0 else (px - ix)) / abs(dx)
                t_dx = 1.0 / abs(dx)
            else:
                t_max_x = 1e30
                t_dx = 1e30
            if dy != 0.0:
                t_max_y = ((iy + 1.0 - py) if dy > 0 else (py - iy)) / abs(dy)
                t_dy = 1.0 / abs(dy)
            else:
                t_max_y = 1e30
                t_dy = 1e30
            while True:
                if not (0 <= ix < w and 0 <= iy < h):
                    break
                last = min(t_max_x, t_max_y) > t_end
                s = state[iy, ix]
                if (s >> 32) << 32 != st:
                    s = st
                    touched[n_touched] = iy * w + ix
                    n_touched += 1
                    if ix < box[0]:
                        box[0] = ix
                    if iy < box[1]:
                        box[1] = iy
                    if ix >= box[2]:
                        box[2] = ix + 1
                    if iy >= box[3]:
                        box[3] = iy + 1
                state[iy, ix] = s + (one_hit if last and is_hit else 1)
                if last:
                    break
                if t_max_x < t_max_y:
                    ix += step_x
                    t_max_x += t_dx
                else:
                    iy += step_y
                    t_max_y += t_dy
        for i in range(n_touched):
            iy = touched[i] // w
            ix = touched[i] - iy * w
            s = state[iy, ix]
            n_hit = (s >> _COUNT_BITS) & pass_mask
            n_pass = s & pass_mask
            if n_hit > 0 and hit_weight * n_hit >= n_pass:
                v = logodds[iy, ix] + l_hit
                logodds[iy, ix] = l_max if v > l_max else v
            else:
                v = logodds[iy, ix] + l_miss
                logodds[iy, ix] = l_min if v < l_min else v
    return stamp0 + n_scans


@nb.njit(cache=True, nogil=True)
def _classify(
    logodds: np.ndarray,
    occ_above: float,
    free_below: float,
    out: np.ndarray,
    x0: int,
    y0: int,
    x1: int,
    y1: int,
) -> None:
    for iy in range(y0, y1):
        for ix in range(x0, x1):
            v = logodds[iy, ix]
            if v > occ_above:
                out[iy, ix] = 100
            elif v < free_below:
                out[iy, ix] = 0
            else:
                out[iy, ix] = -1


class OccupancyGrid:
    """A log-odds grid over ``bounds`` = (xmin, ymin, xmax, ymax) of the map frame."""

    def __init__(self, bounds: tuple[float, float, float, float], config: OccupancyConfig | None = None):
        self.config = config or OccupancyConfig()
        res = self.config.resolution_m
        x0, y0, x1, y1 = bounds
        self.resolution = res
        self.origin = (math.floor(x0 / res) * res, math.floor(y0 / res) * res)
        self.width = max(1, math.ceil((x1 - self.origin[0]) / res))
        self.height = max(1, math.ceil((y1 - self.origin[1]) / res))
        # zero pages stay unresident until a scan touches them: the memory follows the rows the robot has
        # seen, not the map's bounding box
        shape = (self.height, self.width)
        self.logodds = lazy_zeros(shape, np.float64)
        self._state = lazy_zeros(shape, np.int64)
        """each cell's (stamp, hits, passes) of the last scan that touched it (see ``_integrate``)"""
        self._next_stamp = 1
        """scan stamps only grow (0 = never touched), so a reset needs no fill"""
        self._box = _empty_box()
        """cells touched since the last reset: every cell outside is unknown"""
        self._dirty = _empty_box()
        """cells whose class may have changed since the cached map was classified"""
        self.version = 0
        self._changes: list[tuple[int, int, int]] = []
        """(version, iy0, iy1) of the last ``CHANGE_LOG`` changes: the rows each touched"""
        self._cache: GridMap | None = None
        self._cache_version = -1

    def reset(self) -> None:
        x0, y0, x1, y1 = (int(v) for v in self._box)
        if x1 > x0 and y1 > y0:
            self.logodds[y0:y1, x0:x1] = 0.0
        _grow(self._dirty, self._box)
        self.version += 1
        self._log_change(self._box)
        self._box = _empty_box()

    def _log_change(self, box: np.ndarray) -> None:
        self._changes.append((self.version, int(box[1]), int(box[3])))
        if len(self._changes) > CHANGE_LOG:
            del self._changes[0]

    def changed_rows(self, since_version: int) -> tuple[int, int] | None:
        """[r0, r1): the rows whose cells may have changed since the map of ``since_version``; None
        when that is further back than the log goes (every row may have)."""
        if self._changes and self._changes[0][0] > since_version + 1:
            return None
        r0, r1 = self.height, 0
        for version, y0, y1 in self._changes:
            if version > since_version and y1 > y0:
                r0, r1 = min(r0, y0), max(r1, y1)
        return (r0, r1) if r1 > r0 else (0, 0)

    @property
    def known_box(self) -> tuple[int, int, int, int]:
        """(ix0, iy0, ix1, iy1), half-open: every cell outside is unknown (empty when x1 <= x0)."""
        x0, y0, x1, y1 = (int(v) for v in self._box)
        return x0, y0, x1, y1

    def integrate(self, poses: np.ndarray, angles: np.ndarray, ranges: np.ndarray, hits: np.ndarray) -> None:
        """Integrate scans: ``poses`` [K, 3] (map frame), ``ranges``/``hits`` [K, B], ``angles`` [B]."""
        c = self.config
        poses = np.ascontiguousarray(np.atleast_2d(poses), dtype=np.float64)
        if len(poses) == 0:
            return
        touched = _empty_box()
        if angles.shape[-1] >= 1 << _COUNT_BITS:
            raise ValueError(
                f"OccupancyGrid.integrate: {angles.shape[-1]} beams a scan; at most {(1 << _COUNT_BITS) - 1}"
            )
        if self._next_stamp + len(poses) >= _STAMP_LIMIT:  # stamps only need to differ from the scan's
            self._state = lazy_zeros(self._state.shape, np.int64)
            self._next_stamp = 1
        self._next_stamp = _integrate(
            self.logodds,
            self._state,
            self._next_stamp,
            1.0 / self.resolution,
            self.origin[0],
            self.origin[1],
            poses,
            np.ascontiguousarray(angles, dtype=np.float64),
            np.ascontiguousarray(np.atleast_2d(ranges), dtype=np.float64),
            np.ascontiguousarray(np.atleast_2d(hits), dtype=np.bool_),
            c.log_odds_hit,
            c.log_odds_miss,
            c.log_odds_min,
            c.log_odds_max,
            c.hit_offset_m,
            c.hit_weight,
            touched,
        )
        _grow(self._box, touched)
        _grow(self._dirty, touched)
        self.version += 1
        self._log_change(touched)

    def to_gridmap(self) -> GridMap:
        """The map as ROS cell values (-1 unknown, 0 free, 100 occupied); cached until the next update."""
        if self._cache is None or self._cache_version != self.version:
            # reclassified where scans or a reset touched it since; a map handed out earlier stays as
            # it was: its cells are copied first unless nothing but this cache holds them (CPython's
            # reference counts: the attribute and the call's argument), which spares a copy of the whole
            # grid per update (16 MB on a 4,000-cell-square map, at the lidar rate)
            if self._cache is None:
                out = np.full((self.height, self.width), CellState.UNKNOWN, dtype=np.int8)
            elif sys.getrefcount(self._cache) <= 2 and sys.getrefcount(self._cache.data) <= 2:
                out = self._cache.data
            else:
                out = self._cache.data.copy()
            x0, y0, x1, y1 = (int(v) for v in self._dirty)
            if x1 > x0 and y1 > y0:
                _classify(
                    self.logodds, self.config.occupied_above, self.config.free_below, out, x0, y0, x1, y1
                )
            self._dirty = _empty_box()
            origin = (self.origin[0], self.origin[1], 0.0)
            self._cache = GridMap(out, self.resolution, origin, known_box=self.known_box)
            self._cache_version = self.version
        return self._cache

    def known_area_m2(self) -> float:
        return self.to_gridmap().known_area_m2()


CHANGE_LOG = 256
"""changes :meth:`OccupancyGrid.changed_rows` can look back over"""


def _empty_box() -> np.ndarray:
    """An empty (ix0, iy0, ix1, iy1) box that any cell grows."""
    big = np.iinfo(np.int64).max
    return np.array([big, big, -1, -1], dtype=np.int64)


def _grow(box: np.ndarray, other: np.ndarray) -> None:
    """``box`` grows (in place) to hold ``other``."""
    if other[2] <= other[0] or other[3] <= other[1]:
        return
    box[0], box[1] = min(box[0], other[0]), min(box[1], other[1])
    box[2], box[3] = max(box[2], other[2]), max(box[3], other[3])
