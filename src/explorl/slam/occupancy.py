"""Log-odds occupancy grid built from depth scans at estimated poses (kernels: `occupancy_kernels`).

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

import numpy as np

from explorl.core.config import OccupancyConfig
from explorl.core.memory import lazy_zeros
from explorl.core.types import CellState
from explorl.slam.occupancy_kernels import (
    _BIG,
    _COUNT_BITS,
    _STAMP_LIMIT,
    classify_cells,
    compact_votes,
    integrate_scan,
    integrate_scans,
    reintegrate_moved,
    vote_room,
)
from explorl.world.gridmap import GridMap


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
        """each cell's (stamp, hits, passes) of the last scan that touched it (see
        :func:`~explorl.slam.occupancy_kernels.integrate_scans`)"""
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
        self._known_cells = 0
        """known cells of the cached map, kept as its cells are classified (:meth:`known_area_m2`)"""
        c = self.config
        self._vote = np.array(
            [c.log_odds_hit, c.log_odds_miss, c.log_odds_min, c.log_odds_max, c.hit_offset_m, c.hit_weight]
        )
        """the kernels' per-scan vote parameters (see :mod:`explorl.slam.occupancy_kernels`)"""
        self._touched = np.empty(0, dtype=np.int64)
        self._packed = np.empty(0, dtype=np.uint16)
        """:meth:`integrate_scan`'s scratch, kept between scans (grown to the longest scan's room)"""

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
        for version, y0, y1 in reversed(self._changes):  # versions only grow: the newest first
            if version <= since_version:
                break
            if y1 > y0:
                r0, r1 = min(r0, y0), max(r1, y1)
        return (r0, r1) if r1 > r0 else (0, 0)

    @property
    def known_box(self) -> tuple[int, int, int, int]:
        """(ix0, iy0, ix1, iy1), half-open: every cell outside is unknown (empty when x1 <= x0)."""
        x0, y0, x1, y1 = (int(v) for v in self._box)
        return x0, y0, x1, y1

    def _inputs(
        self, poses: np.ndarray, angles: np.ndarray, ranges: np.ndarray, hits: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The kernels' arrays; clears the scan state when the stamps of ``len(poses)`` more scans
        would pass their limit (stamps only need to differ from the scan's)."""
        _check_beams(angles)
        poses = np.ascontiguousarray(np.atleast_2d(poses), dtype=np.float64)
        if self._next_stamp + len(poses) >= _STAMP_LIMIT:
            self._state = lazy_zeros(self._state.shape, np.int64)
            self._next_stamp = 1
        return (
            poses,
            np.ascontiguousarray(angles, dtype=np.float64),
            np.ascontiguousarray(np.atleast_2d(ranges), dtype=np.float64),
            np.ascontiguousarray(np.atleast_2d(hits), dtype=np.bool_),
        )

    def _changed(self, box: np.ndarray) -> None:
        _grow(self._dirty, box)
        self.version += 1
        self._log_change(box)

    def integrate(
        self,
        poses: np.ndarray,
        angles: np.ndarray,
        ranges: np.ndarray,
        hits: np.ndarray,
        votes: ScanVotes | None = None,
    ) -> np.ndarray:
        """Integrate scans: ``poses`` [K, 3] (map frame), ``ranges``/``hits`` [K, B], ``angles`` [B].
        Returns [K, 4] the cell box (ix0, iy0, ix1, iy1, half-open) each scan visited (what
        :meth:`rebuild` takes); each scan's votes are appended to ``votes`` when given."""
        poses, angles, ranges, hits = self._inputs(poses, angles, ranges, hits)
        boxes = np.empty((len(poses), 4), dtype=np.int64)
        if len(poses) == 0:
            return boxes
        touched = _empty_box()
        inv_res = 1.0 / self.resolution
        if votes is None:
            self._next_stamp, _, _ = integrate_scans(
                self.logodds, self._state, self._next_stamp, inv_res, self.origin[0], self.origin[1],
                poses, angles, ranges, hits, self._vote, boxes, touched, _NO_VOTES, 0, _NO_META, 0,
            )  # fmt: skip
        else:  # the kernel stops where the room runs out: room for the rest, at the votes a scan so far
            room = vote_room(ranges, len(angles), inv_res, self.config.hit_offset_m)
            meta = votes.extend(len(poses))
            k = 0
            while k < len(poses):
                buf = votes.reserve(room + votes.expected(len(poses) - k))
                self._next_stamp, votes.used, done = integrate_scans(
                    self.logodds, self._state, self._next_stamp, inv_res, self.origin[0], self.origin[1],
                    poses[k:], angles, ranges[k:], hits[k:], self._vote, boxes[k:], touched, buf,
                    votes.used, meta[k:], room,
                )  # fmt: skip
                k += done
            votes.trim()
        _grow(self._box, touched)
        self._changed(touched)
        return boxes

    def integrate_scan(
        self,
        pose: np.ndarray,
        angles: np.ndarray,
        ranges: np.ndarray,
        hits: np.ndarray,
        votes: ScanVotes | None = None,
    ) -> np.ndarray:
        """:meth:`integrate` of one scan, ``pose`` [3], ``ranges``/``hits`` [B]: the same cells, votes
        and state, with the bookkeeping in the kernel (the per-scan path of a depth scan, where
        :meth:`integrate`'s Python around the kernel cost about as much as the kernel). Returns the
        scan's cell box [4]."""
        _check_beams(angles)
        if self._next_stamp + 1 >= _STAMP_LIMIT:
            self._state = lazy_zeros(self._state.shape, np.int64)
            self._next_stamp = 1
        f64 = np.float64
        pose, angles = np.ascontiguousarray(pose, f64), np.ascontiguousarray(angles, f64)
        ranges, hits = np.ascontiguousarray(ranges, f64), np.ascontiguousarray(hits, np.bool_)
        box = np.empty(4, dtype=np.int64)
        if votes is None:
            buf, used, row = _NO_VOTES, 0, _NO_ROW
        else:
            buf, used, row = votes.reserve(0), votes.used, votes.extend(1)[0]
        while True:
            used, need = integrate_scan(
                self.logodds, self._state, self._next_stamp, 1.0 / self.resolution, self.origin[0],
                self.origin[1], pose, angles, ranges, hits, self._vote, box, self._box, self._dirty,
                self._touched, self._packed, buf, used, row, votes is not None,
            )  # fmt: skip
            if not need:
                break
            if len(self._touched) < need:
                self._touched = np.empty(need, dtype=np.int64)
                self._packed = np.empty(need, dtype=np.uint16)
            if votes is not None:
                buf = votes.reserve(need)
        self._next_stamp += 1
        if votes is not None:
            votes.used = used
            votes.trim()
        self.version += 1
        self._log_change(box if box[2] > box[0] else _EMPTY_BOX)
        return box

    def rebuild(
        self,
        poses: np.ndarray,
        angles: np.ndarray,
        ranges: np.ndarray,
        hits: np.ndarray,
        at: np.ndarray,
        boxes: np.ndarray,
        votes: ScanVotes | None = None,
    ) -> int:
        """The map of every scan (``ranges``/``hits`` [K, B]) at ``poses`` [K, 3], bit for bit what
        :meth:`reset` and :meth:`integrate` of them all give, for a map that holds exactly those scans,
        integrated in order at ``at`` [K, 3] with visited ``boxes`` [K, 4] (both updated in place), and
        with ``votes`` (updated too) holding exactly their votes, when given.

        Only the cells a scan whose pose changed visits, before or after, change: their blocks of
        ``REBUILD_BLOCK`` cells square are cleared and re-integrated from every scan that meets them
        (a loop closure on a big map moves a part of it); with ``votes``, a scan that did not move
        casts its kept votes again instead of being traced. Where that would cost more than
        integrating every scan, all are. Returns how many scans were re-integrated."""
        if votes is not None and len(votes) != len(poses):
            raise ValueError(f"OccupancyGrid.rebuild: votes of {len(votes)} scans for {len(poses)} scans")
        moved = np.any(poses != at, axis=1)
        n_moved = int(np.count_nonzero(moved))
        if n_moved == 0:
            return 0
        poses, angles, ranges, hits = self._inputs(poses, angles, ranges, hits)
        region = _empty_box()
        buf, meta = (_NO_VOTES, _NO_META) if votes is None else (votes.reserve(0), votes.meta)
        stamp, fresh, n_fresh = reintegrate_moved(
            self.logodds, self._state, self._next_stamp, 1.0 / self.resolution, self.origin[0],
            self.origin[1], poses, np.ascontiguousarray(at, dtype=np.float64), moved, angles, ranges, hits,
            self._vote, boxes, REBUILD_BLOCK.bit_length() - 1, region, buf, meta,
        )  # fmt: skip
        at[moved] = poses[moved]
        if stamp < 0:
            self.reset()
            if votes is not None:
                votes.clear()
            boxes[:] = self.integrate(poses, angles, ranges, hits, votes)
            return len(poses)
        if votes is not None:
            votes.append_moved(moved, fresh, n_fresh)
        n = stamp - self._next_stamp
        self._next_stamp = stamp
        self._box = _union(boxes)
        self._changed(region)
        return n

    def to_gridmap(self) -> GridMap:
        """The map as ROS cell values (-1 unknown, 0 free, 100 occupied); cached until the next update."""
        if self._cache is None or self._cache_version != self.version:
            # reclassified where scans or a reset touched it since; a map handed out earlier stays as
            # it was: its cells are copied first unless nothing but this cache holds them (CPython's
            # reference counts: the attribute and the call's argument), which spares a copy of the whole
            # grid per update (16 MB on a 4,000-cell-square map, at the lidar rate)
            if self._cache is None:
                out = np.full((self.height, self.width), CellState.UNKNOWN, dtype=np.int8)
                self._known_cells = 0
            elif sys.getrefcount(self._cache) <= 2 and sys.getrefcount(self._cache.data) <= 2:
                out = self._cache.data
            else:
                out = self._cache.data.copy()
            x0, y0, x1, y1 = (int(v) for v in self._dirty)
            if x1 > x0 and y1 > y0:
                self._known_cells += classify_cells(
                    self.logodds, self.config.occupied_above, self.config.free_below, out, x0, y0, x1, y1
                )
            self._dirty = _empty_box()
            origin = (self.origin[0], self.origin[1], 0.0)
            self._cache = GridMap(out, self.resolution, origin, known_box=self.known_box)
            self._cache_version = self.version
        return self._cache

    def known_area_m2(self) -> float:
        """The map's known area [m^2]: :meth:`GridMap.known_area_m2` of :meth:`to_gridmap`, from a count
        kept as cells are classified instead of a count over the known box (the episode asks at every
        step while a re-decision waits for the map to grow: on a big map that count was ~6 % of the wall
        time)."""
        self.to_gridmap()
        return float(self._known_cells) * self.resolution**2


CHANGE_LOG = 256
"""changes :meth:`OccupancyGrid.changed_rows` can look back over"""
REBUILD_BLOCK = 8
"""cells per side of the blocks :meth:`OccupancyGrid.rebuild` clears and re-integrates (a power of 2)"""


_EMPTY_BOX = np.array([_BIG, _BIG, -1, -1], dtype=np.int64)
_NO_VOTES = np.empty(0, dtype=np.uint16)
_NO_META = np.empty((0, 3), dtype=np.int64)
_NO_ROW = np.zeros(3, dtype=np.int64)


class ScanVotes:
    """What each integrated scan voted on each cell it touched, kept for :meth:`OccupancyGrid.rebuild`:
    a scan that did not move casts these votes again instead of tracing its beams (a rebuild after a
    loop closure on a big map re-integrates thousands of scans that did not move, for the cells the
    moved ones share with them).

    A vote is 16 bits, the cell's offset in the scan's visited box and whether it was a hit
    (``occupancy_kernels._pack_vote``): about 1.7 kB a scan of 128 beams to 4 m at 0.1 m cells. A
    scan whose box is too big for 16 bits keeps none (count -1) and is traced. The buffer grows and
    shrinks in place (``ndarray.resize``: a big one is remapped, not copied), and a moved scan's old
    votes, left behind, are dropped in place once they pass a quarter of the live ones, so the store
    stays within about 1.4x its live votes (a second buffer at each growth or compaction would double
    it: 1.7 kB a scan is the biggest store of a long episode, above the scans' own 1.2 kB)."""

    def __init__(self) -> None:
        self._buf = np.empty(1 << 16, dtype=np.uint16)
        """the packed votes (never handed out: a resize may move them)"""
        self.used = 0
        self._meta = np.zeros((64, 3), dtype=np.int64)
        self.n = 0

    def __len__(self) -> int:
        return self.n

    @property
    def meta(self) -> np.ndarray:
        """[S, 3] each scan's (offset, count or -1, column bits), in integration order."""
        return self._meta[: self.n]

    def votes(self, s: int) -> np.ndarray:
        """A copy of scan ``s``'s packed votes (empty when it keeps none)."""
        o, c, _ = self._meta[s]
        return self._buf[o : o + max(c, 0)].copy()

    @property
    def capacity(self) -> int:
        return len(self._buf)

    def extend(self, k: int) -> np.ndarray:
        """Room for ``k`` more scans: their rows of :attr:`meta`."""
        if self.n + k > len(self._meta):
            grown = np.zeros((max(2 * len(self._meta), self.n + k), 3), dtype=np.int64)
            grown[: self.n] = self._meta[: self.n]
            self._meta = grown
        self.n += k
        return self._meta[self.n - k : self.n]

    def reserve(self, n: int) -> np.ndarray:
        """The buffer, with room for ``n`` more votes (grown by an eighth or more)."""
        need = self.used + n
        if need > len(self._buf):
            self._buf.resize(max(need, len(self._buf) + len(self._buf) // 8), refcheck=False)
        return self._buf

    def clear(self) -> None:
        self.used, self.n = 0, 0

    def expected(self, k: int) -> int:
        """About the votes the last ``k`` scans (not integrated yet) will cast: a quarter more than
        those before them cast a scan, or 1,024 a scan."""
        before = self.n - k
        per = self.used / before if before > 0 and self.used > 0 else 1024.0
        return int(1.25 * per * k)

    @property
    def live(self) -> int:
        """votes of the scans as they are now (the rest of :attr:`used` is left behind by moves)"""
        return int(np.maximum(self.meta[:, 1], 0).sum())

    def append_moved(self, moved: np.ndarray, fresh: np.ndarray, n_fresh: int) -> None:
        """After a rebuild: the moved scans' new votes (``fresh``, their ``meta`` rows pointing into it)
        appended; then the votes left behind dropped once they pass a quarter of the live ones."""
        buf = self.reserve(n_fresh)
        buf[self.used : self.used + n_fresh] = fresh[:n_fresh]
        self._meta[: self.n][moved, 0] += self.used
        self.used += n_fresh
        live = self.live
        if self.used > live + live // 4 + (1 << 16):
            order = np.argsort(self.meta[:, 0], kind="stable")
            self.used = compact_votes(self._buf, self.meta, order)
            self.trim()

    def trim(self) -> None:
        """Give back the room beyond an eighth more than the votes (a batch's worst case, a compaction)."""
        if len(self._buf) > self.used + self.used // 8 + (1 << 16):
            self._buf.resize(self.used + self.used // 16 + (1 << 16), refcheck=False)


def _check_beams(angles: np.ndarray) -> None:
    """The per-cell counts hold at most ``2**_COUNT_BITS - 1`` beams a scan."""
    if angles.shape[-1] >= 1 << _COUNT_BITS:
        raise ValueError(
            f"OccupancyGrid.integrate: {angles.shape[-1]} beams a scan; at most {(1 << _COUNT_BITS) - 1}"
        )


def _empty_box() -> np.ndarray:
    """An empty (ix0, iy0, ix1, iy1) box that any cell grows (a copy: ``np.iinfo`` costs ~5 us a call,
    and this runs at every depth scan)."""
    return _EMPTY_BOX.copy()


def _union(boxes: np.ndarray) -> np.ndarray:
    """The smallest box holding every non-empty box of ``boxes`` [K, 4]."""
    keep = boxes[(boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])]
    if not len(keep):
        return _empty_box()
    return np.array([keep[:, 0].min(), keep[:, 1].min(), keep[:, 2].max(), keep[:, 3].max()], dtype=np.int64)


def _grow(box: np.ndarray, other: np.ndarray) -> None:
    """``box`` grows (in place) to hold ``other``."""
    if other[2] <= other[0] or other[3] <= other[1]:
        return
    box[0], box[1] = min(box[0], other[0]), min(box[1], other[1])
    box[2], box[3] = max(box[2], other[2]), max(box[3], other[3])
