"""The occupancy grid's numba kernels: tracing a scan's beams into per-cell votes, integrating scans,
re-integrating where scans moved, classifying log-odds into cell values (used by
:class:`explorl.slam.occupancy.OccupancyGrid`).

``vote`` is the per-scan vote's parameters as one float64 array: (log_odds_hit, log_odds_miss,
log_odds_min, log_odds_max, hit_offset_m, hit_weight), see :class:`explorl.core.config.OccupancyConfig`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from explorl.world.grid_walk import walk_start

_COUNT_BITS = 16
"""a cell's per-scan state: the scan's stamp in the high 32 bits, hits and passes 16 bits each"""
_STAMP_LIMIT = 1 << 31
"""stamps stay below this; the state array is cleared when they would pass it"""
_BIG = np.iinfo(np.int64).max
"""the low corner of an empty box"""


_ALL, _MASKED = 0, 1
"""where :func:`_scan` votes: in every cell a scan's beams visit, or in those of marked blocks"""


@nb.njit(cache=True, nogil=True)
def _scan(
    logodds: np.ndarray,
    state: np.ndarray,
    st: np.int64,
    inv_res: float,
    ox: float,
    oy: float,
    pose: np.ndarray,
    angles: np.ndarray,
    ranges: np.ndarray,
    hits: np.ndarray,
    vote: np.ndarray,
    blocks: np.ndarray,
    shift: int,
    mode: int,
    sat: np.ndarray,
    touched: np.ndarray,
    box: np.ndarray,
) -> None:
    """One scan (stamp ``st``): its beams traced cell by cell (Amanatides-Woo), each cell's hits and
    passes counted, then voted on; ``mode`` _MASKED counts only the cells whose block
    ``blocks[iy >> shift, ix >> shift]`` is marked. ``box`` (ix0, iy0, ix1, iy1, half-open) is set to
    the cells visited (a beam's span is its first and last cell). With a summed-area table ``sat`` of
    the blocks (not 1 x 1), _MASKED skips every beam whose ends' box meets no marked block, and ``box``
    then holds the other beams' cells only."""
    h, w = logodds.shape
    l_hit, l_miss, l_min, l_max, hit_offset, hit_weight = vote[0], vote[1], vote[2], vote[3], vote[4], vote[5]
    pass_mask = (1 << _COUNT_BITS) - 1
    one_hit = 1 << _COUNT_BITS
    n_touched = 0
    px = (pose[0] - ox) * inv_res
    py = (pose[1] - oy) * inv_res
    bx0, by0, bx1, by1 = w, h, -1, -1
    skip = mode == _MASKED and sat.shape[0] > 1
    for b in range(angles.shape[0]):
        a = pose[2] + angles[b]
        dx = math.cos(a)
        dy = math.sin(a)
        is_hit = hits[b]
        t_end = (ranges[b] + (hit_offset if is_hit else 0.0)) * inv_res
        ix, iy, step_x, step_y, t_max_x, t_max_y, t_dx, t_dy = walk_start(px, py, dx, dy)
        if not (0 <= ix < w and 0 <= iy < h):
            continue
        if skip:
            ex, ey = math.floor(px + t_end * dx), math.floor(py + t_end * dy)
            a0 = max(min(ix, ex) - 1, 0) >> shift
            b0 = max(min(iy, ey) - 1, 0) >> shift
            a1 = (min(max(ix, ex) + 1, w - 1) >> shift) + 1
            b1 = (min(max(iy, ey) + 1, h - 1) >> shift) + 1
            if sat[b1, a1] - sat[b0, a1] - sat[b1, a0] + sat[b0, a0] == 0:
                continue
        bx0, by0 = min(bx0, ix), min(by0, iy)
        bx1, by1 = max(bx1, ix), max(by1, iy)
        while True:
            lx, ly = ix, iy
            last = min(t_max_x, t_max_y) > t_end
            if mode == _ALL or blocks[iy >> shift, ix >> shift]:
                s = state[iy, ix]
                if (s >> 32) << 32 != st:
                    s = st
                    touched[n_touched] = iy * w + ix
                    n_touched += 1
                state[iy, ix] = s + (one_hit if last and is_hit else 1)
            if last:
                break
            if t_max_x < t_max_y:
                ix += step_x
                t_max_x += t_dx
            else:
                iy += step_y
                t_max_y += t_dy
            if not (0 <= ix < w and 0 <= iy < h):
                break
        bx0, by0 = min(bx0, lx), min(by0, ly)
        bx1, by1 = max(bx1, lx), max(by1, ly)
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
    if bx1 < 0:
        box[0], box[1], box[2], box[3] = _BIG, _BIG, -1, -1
    else:
        box[0], box[1], box[2], box[3] = bx0, by0, bx1 + 1, by1 + 1


@nb.njit(cache=True, nogil=True)
def _touched_buffer(ranges: np.ndarray, n_beams: int, inv_res: float, hit_offset: float) -> np.ndarray:
    """Room for the cells one of these scans touches (a beam visits at most 2 t + 2 cells)."""
    max_t = 0.0
    for k in range(ranges.shape[0]):
        for b in range(ranges.shape[1]):
            if ranges[k, b] > max_t:
                max_t = ranges[k, b]
    return np.empty(n_beams * (int(2.0 * (max_t + hit_offset) * inv_res) + 4), dtype=np.int64)


@nb.njit(cache=True, nogil=True)
def integrate_scans(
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
    vote: np.ndarray,
    boxes: np.ndarray,
    union: np.ndarray,
) -> int:
    """Integrate scans in order; returns the next stamp. ``boxes[k]`` is set to the cells scan ``k``
    visits, ``union`` grows to hold them all.

    ``state`` packs what a scan counts in a cell into one int64 (one memory access per visited cell):
    the stamp of the last scan that touched it (high 32 bits), that scan's hits (next 16) and passes
    (low 16); a stamp other than the current scan's reads as zero counts."""
    touched = _touched_buffer(ranges, angles.shape[0], inv_res, vote[4])
    no_blocks = np.zeros((1, 1), dtype=np.int64)
    for k in range(poses.shape[0]):
        _scan(
            logodds, state, np.int64(stamp0 + k) << 32, inv_res, ox, oy, poses[k], angles, ranges[k],
            hits[k], vote, no_blocks, 0, _ALL, no_blocks, touched, boxes[k],
        )  # fmt: skip
        if boxes[k, 2] > boxes[k, 0]:
            union[0], union[1] = min(union[0], boxes[k, 0]), min(union[1], boxes[k, 1])
            union[2], union[3] = max(union[2], boxes[k, 2]), max(union[3], boxes[k, 3])
    return stamp0 + poses.shape[0]


@nb.njit(cache=True, nogil=True)
def _reach_box(
    pose: np.ndarray,
    angles: np.ndarray,
    ranges: np.ndarray,
    hits: np.ndarray,
    inv_res: float,
    ox: float,
    oy: float,
    hit_offset: float,
    w: int,
    h: int,
    box: np.ndarray,
) -> None:
    """A box (clipped to the grid) holding every cell a scan at ``pose`` visits: a beam's cells lie
    between the cells of its two ends, each widened by a cell against rounding."""
    px = (pose[0] - ox) * inv_res
    py = (pose[1] - oy) * inv_res
    x0, y0, x1, y1 = math.floor(px), math.floor(py), math.floor(px), math.floor(py)
    for b in range(angles.shape[0]):
        a = pose[2] + angles[b]
        t = (ranges[b] + (hit_offset if hits[b] else 0.0)) * inv_res
        ex, ey = math.floor(px + t * math.cos(a)), math.floor(py + t * math.sin(a))
        x0, y0, x1, y1 = min(x0, ex), min(y0, ey), max(x1, ex), max(y1, ey)
    box[0], box[1] = max(x0 - 1, 0), max(y0 - 1, 0)
    box[2], box[3] = min(x1 + 2, w), min(y1 + 2, h)


@nb.njit(cache=True, nogil=True)
def _mark_box(blocks: np.ndarray, shift: int, box: np.ndarray) -> None:
    """Mark every block (``2**shift`` cells square) that meets the cell box (half-open; may be empty)."""
    if box[2] <= box[0] or box[3] <= box[1]:
        return
    blocks[box[1] >> shift : ((box[3] - 1) >> shift) + 1, box[0] >> shift : ((box[2] - 1) >> shift) + 1] = 1


@nb.njit(cache=True, nogil=True)
def reintegrate_moved(
    logodds: np.ndarray,
    state: np.ndarray,
    stamp0: int,
    inv_res: float,
    ox: float,
    oy: float,
    poses: np.ndarray,
    old_poses: np.ndarray,
    moved: np.ndarray,
    angles: np.ndarray,
    ranges: np.ndarray,
    hits: np.ndarray,
    vote: np.ndarray,
    boxes: np.ndarray,
    shift: int,
    region: np.ndarray,
) -> int:
    """The map with every scan at ``poses``, given it holds them at ``old_poses`` (equal but where
    ``moved``) and ``boxes`` are their visited cells. The blocks (``2**shift`` cells square) that a
    moved scan's box meets, at its old pose or its new one (a superset of the cells it visits, cheaper
    to find), are cleared and re-integrated from every scan that meets them, in order: each of their
    cells gets the same sequence of votes as in a whole rebuild, and every other cell keeps its value.
    Returns the next stamp (``region``: the blocks' cell box), or -1, changing nothing, when more than
    half the scans moved or the replay would cost more than a whole rebuild."""
    h, w = logodds.shape
    n = poses.shape[0]
    n_moved = int(np.count_nonzero(moved))
    if 2 * n_moved > n:
        return -1
    bh = ((h - 1) >> shift) + 1
    bw = ((w - 1) >> shift) + 1
    blocks = np.zeros((bh, bw), dtype=np.int64)
    touched = _touched_buffer(ranges, angles.shape[0], inv_res, vote[4])
    box = np.empty(4, dtype=np.int64)
    for s in range(n):
        if moved[s]:
            _mark_box(blocks, shift, boxes[s])
            _reach_box(poses[s], angles, ranges[s], hits[s], inv_res, ox, oy, vote[4], w, h, box)
            _mark_box(blocks, shift, box)
    sat = np.zeros((bh + 1, bw + 1), dtype=np.int64)
    bx0, by0, bx1, by1 = bw, bh, -1, -1
    for by in range(bh):
        row = 0
        for bx in range(bw):
            if blocks[by, bx]:
                row += 1
                bx0, by0 = min(bx0, bx), min(by0, by)
                bx1, by1 = max(bx1, bx), max(by1, by)
            sat[by + 1, bx + 1] = sat[by, bx + 1] + row
    sel = np.zeros(n, dtype=np.bool_)
    n_sel = 0
    for s in range(n):
        x0, y0, x1, y1 = boxes[s, 0], boxes[s, 1], boxes[s, 2], boxes[s, 3]
        if not moved[s]:
            if x1 <= x0 or y1 <= y0:
                continue
            a0, b0 = x0 >> shift, y0 >> shift
            a1, b1 = ((x1 - 1) >> shift) + 1, ((y1 - 1) >> shift) + 1
            if sat[b1, a1] - sat[b0, a1] - sat[b1, a0] + sat[b0, a0] == 0:
                continue
        sel[s] = True
        n_sel += 1
    if n_sel + n_moved > n:
        return -1
    for by in range(by0, by1 + 1):
        for bx in range(bx0, bx1 + 1):
            if blocks[by, bx]:
                y0, x0 = by << shift, bx << shift
                logodds[y0 : min(h, y0 + (1 << shift)), x0 : min(w, x0 + (1 << shift))] = 0.0
    no_sat = np.zeros((1, 1), dtype=np.int64)
    k = 0
    for s in range(n):
        if not sel[s]:
            continue
        _scan(
            logodds, state, np.int64(stamp0 + k) << 32, inv_res, ox, oy, poses[s], angles, ranges[s],
            hits[s], vote, blocks, shift, _MASKED, no_sat if moved[s] else sat,
            touched, box,
        )  # fmt: skip
        if moved[s]:
            boxes[s] = box
        k += 1
    region[0], region[1] = bx0 << shift, by0 << shift
    region[2], region[3] = min(w, (bx1 + 1) << shift), min(h, (by1 + 1) << shift)
    return stamp0 + k


@nb.njit(cache=True, nogil=True)
def classify_cells(
    logodds: np.ndarray,
    occ_above: float,
    free_below: float,
    out: np.ndarray,
    x0: int,
    y0: int,
    x1: int,
    y1: int,
) -> int:
    """``out``'s cells in [x0, x1) x [y0, y1) classified from ``logodds`` (100 occupied, 0 free, -1
    unknown); returns how many more of them are known (not -1) than before."""
    grown = 0
    for iy in range(y0, y1):
        for ix in range(x0, x1):
            v = logodds[iy, ix]
            was_known = out[iy, ix] != -1
            if v > occ_above:
                out[iy, ix] = 100
                grown += 0 if was_known else 1
            elif v < free_below:
                out[iy, ix] = 0
                grown += 0 if was_known else 1
            else:
                out[iy, ix] = -1
                grown -= 1 if was_known else 0
    return grown
