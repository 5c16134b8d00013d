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


_REPLAY_PER_TRACE = 6
"""scans whose kept votes a rebuild casts again in the time it traces one (about 830 cells voted on
against ~5,300 visited by 128 beams of 4 m, at 0.1 m cells)"""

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
    packed: np.ndarray,
) -> tuple[int, int]:
    """One scan (stamp ``st``): its beams traced cell by cell (Amanatides-Woo), each cell's hits and
    passes counted, then voted on; ``mode`` _MASKED counts only the cells whose block
    ``blocks[iy >> shift, ix >> shift]`` is marked. ``box`` (ix0, iy0, ix1, iy1, half-open) is set to
    the cells visited (a beam's span is its first and last cell). With a summed-area table ``sat`` of
    the blocks (not 1 x 1), _MASKED skips every beam whose ends' box meets no marked block, and ``box``
    then holds the other beams' cells only.

    Returns (cells voted on, ``kx``). With a non-empty ``packed`` (room for every cell), the votes are
    written there as :func:`_pack_vote` packs them against ``box`` with ``kx`` bits for a column
    (-1: the box is too big for 16 bits, nothing written)."""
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
    kx = _column_bits(bx1 + 1 - bx0, by1 + 1 - by0) if packed.shape[0] > 0 and bx1 >= 0 else -1
    for i in range(n_touched):
        iy = touched[i] // w
        ix = touched[i] - iy * w
        s = state[iy, ix]
        n_hit = (s >> _COUNT_BITS) & pass_mask
        n_pass = s & pass_mask
        hit = n_hit > 0 and hit_weight * n_hit >= n_pass
        _cast(logodds, iy, ix, hit, l_hit, l_miss, l_min, l_max)
        if kx >= 0:
            packed[i] = _pack_vote(ix - bx0, iy - by0, kx, hit)
    if bx1 < 0:
        box[0], box[1], box[2], box[3] = _BIG, _BIG, -1, -1
    else:
        box[0], box[1], box[2], box[3] = bx0, by0, bx1 + 1, by1 + 1
    return n_touched, kx


@nb.njit(cache=True, nogil=True, inline="always")
def _cast(
    logodds: np.ndarray, iy: int, ix: int, hit: bool, l_hit: float, l_miss: float, l_min: float, l_max: float
) -> None:
    """One scan's vote on a cell: ``l_hit`` up to ``l_max`` for a hit, else ``l_miss`` down to ``l_min``."""
    if hit:
        v = logodds[iy, ix] + l_hit
        logodds[iy, ix] = l_max if v > l_max else v
    else:
        v = logodds[iy, ix] + l_miss
        logodds[iy, ix] = l_min if v < l_min else v


@nb.njit(cache=True, nogil=True, inline="always")
def _column_bits(bw: int, bh: int) -> int:
    """Bits for a column offset in a ``bw`` x ``bh`` box, or -1 when a packed vote of it would not
    fit in 16 bits."""
    kx = 0
    while (1 << kx) < bw:
        kx += 1
    return kx if ((bh - 1) << kx) < (1 << 15) else -1


@nb.njit(cache=True, nogil=True, inline="always")
def _pack_vote(dx: int, dy: int, kx: int, hit: bool) -> np.uint16:
    """A scan's vote on the cell (dx, dy) of its box: (dy << kx | dx) << 1 | hit."""
    return np.uint16((((dy << kx) | dx) << 1) | (1 if hit else 0))


@nb.njit(cache=True, nogil=True)
def _keep_votes(packed: np.ndarray, n: int, kx: int, buf: np.ndarray, used: int, meta: np.ndarray) -> int:
    """A scan's ``n`` packed votes appended to ``buf`` (after ``used``; the caller made room) and
    ``meta`` (offset, count, kx) set to them; count -1 when they could not be packed (``kx`` -1).
    Returns the new ``used``."""
    if kx < 0 and n > 0:
        meta[0], meta[1], meta[2] = used, -1, 0
        return used
    if used + n > buf.shape[0]:
        raise ValueError("ScanVotes: no room for a scan's votes")
    buf[used : used + n] = packed[:n]
    meta[0], meta[1], meta[2] = used, n, max(kx, 0)
    return used + n


@nb.njit(cache=True, nogil=True)
def _replay(
    logodds: np.ndarray,
    buf: np.ndarray,
    meta: np.ndarray,
    box: np.ndarray,
    vote: np.ndarray,
    blocks: np.ndarray,
    shift: int,
) -> None:
    """A scan's kept votes (``meta``: offset, count, kx; packed against ``box``) cast again on the
    cells of marked blocks: what :func:`_scan` at the pose they were kept at gives those cells, with
    no beam traced."""
    l_hit, l_miss, l_min, l_max = vote[0], vote[1], vote[2], vote[3]
    off, n, kx = meta[0], meta[1], meta[2]
    mx = (1 << kx) - 1
    x0, y0 = box[0], box[1]
    for i in range(off, off + n):
        p = np.int64(buf[i])
        ix = x0 + ((p >> 1) & mx)
        iy = y0 + (p >> (kx + 1))
        if blocks[iy >> shift, ix >> shift]:
            _cast(logodds, iy, ix, (p & 1) != 0, l_hit, l_miss, l_min, l_max)


@nb.njit(cache=True, nogil=True)
def compact_votes(buf: np.ndarray, meta: np.ndarray, order: np.ndarray) -> int:
    """The kept votes of every scan in ``meta`` (offset, count, kx) moved down in ``buf`` over the
    votes left behind, in place; ``order``: the scans by ascending offset, so no scan's votes are
    overwritten before they are moved. Returns the votes kept."""
    used = 0
    for j in range(order.shape[0]):
        s = order[j]
        n = max(meta[s, 1], 0)
        o = meta[s, 0]
        if o != used:
            for i in range(n):  # forwards: the destination lies below the source
                buf[used + i] = buf[o + i]
        meta[s, 0] = used
        used += n
    return used


@nb.njit(cache=True, nogil=True)
def vote_room(ranges: np.ndarray, n_beams: int, inv_res: float, hit_offset: float) -> int:
    """The most cells one of these scans can touch (a beam visits at most 2 t + 2 cells)."""
    max_t = 0.0
    for k in range(ranges.shape[0]):
        for b in range(ranges.shape[1]):
            if ranges[k, b] > max_t:
                max_t = ranges[k, b]
    return n_beams * (int(2.0 * (max_t + hit_offset) * inv_res) + 4)


@nb.njit(cache=True, nogil=True)
def _touched_buffer(ranges: np.ndarray, n_beams: int, inv_res: float, hit_offset: float) -> np.ndarray:
    """Room for the cells one of these scans touches."""
    return np.empty(vote_room(ranges, n_beams, inv_res, hit_offset), dtype=np.int64)


@nb.njit(cache=True, nogil=True)
def integrate_scan(
    logodds: np.ndarray,
    state: np.ndarray,
    stamp: int,
    inv_res: float,
    ox: float,
    oy: float,
    pose: np.ndarray,
    angles: np.ndarray,
    ranges: np.ndarray,
    hits: np.ndarray,
    vote: np.ndarray,
    box: np.ndarray,
    grid_box: np.ndarray,
    dirty: np.ndarray,
    touched: np.ndarray,
    packed: np.ndarray,
    buf: np.ndarray,
    used: int,
    meta: np.ndarray,
    keep: bool,
) -> tuple[int, int]:
    """One scan (stamp ``stamp``) integrated into the caller's scratch ``touched`` and ``packed``
    (:meth:`OccupancyGrid.integrate_scan` keeps them between scans), its votes kept in ``buf`` with
    ``keep`` (``meta`` its row), ``box`` set to the cells it visits and ``grid_box`` and ``dirty``
    grown to hold them. Returns (``used`` after its votes, 0), or (``used``, the room it needs)
    having done nothing when the scratch or ``buf`` (with ``keep``) is short of it: the caller grows
    them and calls again. :func:`integrate_scans` calls it scan by scan."""
    max_t = 0.0
    for b in range(ranges.shape[0]):
        if ranges[b] > max_t:
            max_t = ranges[b]
    room = angles.shape[0] * (int(2.0 * (max_t + vote[4]) * inv_res) + 4)  # vote_room's
    if touched.shape[0] < room or (keep and (packed.shape[0] < room or used + room > buf.shape[0])):
        return used, room
    no_blocks = np.zeros((1, 1), dtype=np.int64)
    n, kx = _scan(
        logodds, state, np.int64(stamp) << 32, inv_res, ox, oy, pose, angles, ranges, hits, vote,
        no_blocks, 0, _ALL, no_blocks, touched, box, packed if keep else packed[:0],
    )  # fmt: skip
    if keep:
        used = _keep_votes(packed, n, kx, buf, used, meta)
    if box[2] > box[0] and box[3] > box[1]:
        for g in (grid_box, dirty):
            g[0], g[1] = min(g[0], box[0]), min(g[1], box[1])
            g[2], g[3] = max(g[2], box[2]), max(g[3], box[3])
    return used, 0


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
    buf: np.ndarray,
    used: int,
    meta: np.ndarray,
    room: int,
) -> tuple[int, int, int]:
    """Integrate scans in order; returns the next stamp, ``used`` after the scans' votes are kept in
    ``buf`` (:func:`_keep_votes`, ``meta[k]`` for scan ``k``; none with an empty ``meta``), and how many
    scans were integrated: it stops before a scan when ``buf`` has no ``room`` (:func:`vote_room`) left
    for its votes.
    ``boxes[k]`` is set to the cells scan ``k`` visits, ``union`` grows to hold them all.

    ``state`` packs what a scan counts in a cell into one int64 (one memory access per visited cell):
    the stamp of the last scan that touched it (high 32 bits), that scan's hits (next 16) and passes
    (low 16); a stamp other than the current scan's reads as zero counts."""
    touched = _touched_buffer(ranges, angles.shape[0], inv_res, vote[4])  # every scan's room
    keep = meta.shape[0] > 0
    packed = np.empty(touched.shape[0] if keep else 0, dtype=np.uint16)
    no_row = np.zeros(3, dtype=np.int64)
    for k in range(poses.shape[0]):
        if keep and used + room > buf.shape[0]:
            return stamp0 + k, used, k
        used, _ = integrate_scan(
            logodds, state, stamp0 + k, inv_res, ox, oy, poses[k], angles, ranges[k], hits[k], vote,
            boxes[k], union, union, touched, packed, buf, used, meta[k] if keep else no_row, keep,
        )  # fmt: skip
    return stamp0 + poses.shape[0], used, poses.shape[0]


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
    buf: np.ndarray,
    meta: np.ndarray,
) -> tuple[int, np.ndarray, int]:
    """The map with every scan at ``poses``, given it holds them at ``old_poses`` (equal but where
    ``moved``) and ``boxes`` are their visited cells. The blocks (``2**shift`` cells square) that a
    moved scan's box meets, at its old pose or its new one (a superset of the cells it visits, cheaper
    to find), are cleared and re-integrated from every scan that meets them, in order: each of their
    cells gets the same sequence of votes as in a whole rebuild, and every other cell keeps its value.

    ``meta`` (offset, count, kx) [S, 3] is where each scan's votes are kept in ``buf`` (none with an
    empty ``meta``, or count -1): a scan that did not move casts its kept votes again
    (:func:`_replay`, about a sixth of a trace), the others are traced and their new votes kept in a
    new buffer, their ``meta`` rows pointing into it. Returns the next stamp, that buffer and its
    votes (``region``: the blocks' cell box), or stamp -1, changing nothing, when the replay would cost
    more than a whole rebuild."""
    h, w = logodds.shape
    n = poses.shape[0]
    n_moved = int(np.count_nonzero(moved))
    keep = meta.shape[0] > 0
    fresh = np.empty(max(n_moved, 1) * 1024 if keep else 0, dtype=np.uint16)
    fused = 0
    if n_moved == n or (not keep and 2 * n_moved > n):
        return -1, fresh, fused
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
    n_traced, n_replayed = 0, 0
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
        if not moved[s] and keep and meta[s, 1] >= 0:
            n_replayed += 1
        else:
            n_traced += 1
    # (without kept votes, the criterion the traced replay has always had: its scans and the moved)
    if n_traced + n_replayed // _REPLAY_PER_TRACE + (0 if keep else n_moved) > n:
        return -1, fresh, fused
    for by in range(by0, by1 + 1):
        for bx in range(bx0, bx1 + 1):
            if blocks[by, bx]:
                y0, x0 = by << shift, bx << shift
                logodds[y0 : min(h, y0 + (1 << shift)), x0 : min(w, x0 + (1 << shift))] = 0.0
    no_sat = np.zeros((1, 1), dtype=np.int64)
    packed = np.empty(touched.shape[0] if keep else 0, dtype=np.uint16)
    no_pack = packed[:0]
    k = 0
    for s in range(n):
        if not sel[s]:
            continue
        if not moved[s] and keep and meta[s, 1] >= 0:
            _replay(logodds, buf, meta[s], boxes[s], vote, blocks, shift)
            k += 1  # a stamp left unused: the stamps count the scans re-integrated
            continue
        # a moved scan's cells all lie in marked blocks (its new reach box is marked): its votes are
        # all counted, and kept for the next rebuild
        m, kx = _scan(
            logodds, state, np.int64(stamp0 + k) << 32, inv_res, ox, oy, poses[s], angles, ranges[s],
            hits[s], vote, blocks, shift, _MASKED, no_sat if moved[s] else sat,
            touched, box, packed if moved[s] else no_pack,
        )  # fmt: skip
        if moved[s]:
            boxes[s] = box
            if keep:
                if fused + m > fresh.shape[0]:
                    grown = np.empty(2 * fresh.shape[0] + m, dtype=np.uint16)
                    grown[:fused] = fresh[:fused]
                    fresh = grown
                fused = _keep_votes(packed, m, kx, fresh, fused, meta[s])
        k += 1
    region[0], region[1] = bx0 << shift, by0 << shift
    region[2], region[3] = min(w, (bx1 + 1) << shift), min(h, (by1 + 1) << shift)
    return stamp0 + k, fresh, fused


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
