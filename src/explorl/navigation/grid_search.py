"""The planner's compiled searches over 8-connected costmap cells (numba; used by
:class:`explorl.navigation.planner.Planner`, whose docstring gives the step costs and the escape).

The A*'s open list orders cells by (key, row-major cell index), a strict order, so among equal-cost
paths the one found does not depend on how the heap happened to be arranged, and a search on a window
of the map (:func:`~explorl.world.gridmap.known_window`; row-major order is kept in a sub-rectangle)
settles its cells in the same order as on the whole map.

The Dijkstra from the robot (:func:`_dijkstra`) gives what that heap gives, bit for bit, at under half
its cost (the heap's pops were three quarters of it): every step costs at least 1 cell, so a bucket of
distances [b, b + 1) holds only final distances once the buckets before it are done (Dial's
algorithm), and its cells can be expanded in any order. The distances are the heap's (each is the
least of its neighbours' distance plus the step, the same sums, and that system has one solution). The
heap's parent of a cell is, of the neighbours whose sum equals its distance, the first it settled:
least distance, then least cell index; the buckets keep that neighbour whatever order they meet them
in.

The two kernels' relaxation loops are written out in each rather than shared: a compiled helper for
the step's cost, inlined or not, made the Dijkstra 2-3x slower (measured on the office's windows).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from explorl.world.frame_kernels import cell_centre


@nb.njit(cache=True, nogil=True)
def _heap_push(hk: np.ndarray, hv: np.ndarray, n: int, key: float, val: int) -> int:
    i = n
    hk[i] = key
    hv[i] = val
    while i > 0:
        p = (i - 1) // 2
        if hk[p] < hk[i] or (hk[p] == hk[i] and hv[p] <= hv[i]):
            break
        hk[p], hk[i] = hk[i], hk[p]
        hv[p], hv[i] = hv[i], hv[p]
        i = p
    return n + 1


@nb.njit(cache=True, nogil=True)
def _heap_pop(hk: np.ndarray, hv: np.ndarray, n: int) -> tuple[float, int, int]:
    key = hk[0]
    val = hv[0]
    n -= 1
    hk[0] = hk[n]
    hv[0] = hv[n]
    i = 0
    while True:
        lft = 2 * i + 1
        if lft >= n:
            break
        m = lft
        r = lft + 1
        if r < n and (hk[r] < hk[lft] or (hk[r] == hk[lft] and hv[r] < hv[lft])):
            m = r
        if hk[i] < hk[m] or (hk[i] == hk[m] and hv[i] <= hv[m]):
            break
        hk[m], hk[i] = hk[i], hk[m]
        hv[m], hv[i] = hv[i], hv[m]
        i = m
    return key, val, n


@nb.njit(cache=True, nogil=True)
def _search(
    cost: np.ndarray,
    start: int,
    goal: int,
    inscribed_factor: float,
    escape2: float,
    clearance: np.ndarray,
    dist: np.ndarray,
    parent: np.ndarray,
    targets: np.ndarray,
) -> int:
    """Dijkstra (goal < 0) or A* to ``goal``; ``dist`` in cells (inf = unreached), ``parent`` flat index.

    Returns 0 when A* found no path, 2 when a Dijkstra stopped because every cell of ``targets`` (flat
    indices; empty: none) was settled, else 1. Settled cells have their final distance and parent, so
    after a stop at the targets those of the targets (and of every cell settled before them) are the
    same as after the whole search; the others may read inf or a longer tentative distance.

    The planner's Dijkstra is :func:`_dijkstra`; this heap's is the reference the tests hold it to.
    """
    h, w = cost.shape
    n_cells = h * w
    dist.fill(np.inf)
    parent.fill(-1)
    closed = np.zeros(n_cells, dtype=np.uint8)  # 1 settled, 2 a target not settled yet
    left = 0
    for t in targets:
        if closed[t] == 0:
            closed[t] = 2
            left += 1
    cap = 8 * n_cells + 8
    hk = np.empty(cap, dtype=np.float64)
    hv = np.empty(cap, dtype=np.int64)
    gx = goal % w if goal >= 0 else 0
    gy = goal // w if goal >= 0 else 0
    sx = start % w
    sy = start // w
    dist.flat[start] = 0.0
    n = _heap_push(hk, hv, 0, 0.0, start)
    dxs = (1, -1, 0, 0, 1, 1, -1, -1)
    dys = (0, 0, 1, -1, 1, -1, 1, -1)
    while n > 0:
        _, u, n = _heap_pop(hk, hv, n)
        if closed[u] == 1:
            continue
        if closed[u] == 2:
            left -= 1
            if left == 0:
                closed[u] = 1
                return 2
        closed[u] = 1
        if u == goal:
            return 1
        ux = u % w
        uy = u // w
        du = dist.flat[u]
        for k in range(8):
            vx = ux + dxs[k]
            vy = uy + dys[k]
            if vx < 0 or vy < 0 or vx >= w or vy >= h:
                continue
            c = cost[vy, vx]
            if c >= 254:
                continue
            if k >= 4:
                # no corner cutting between two lethal cells
                if cost[uy, vx] >= 254 and cost[vy, ux] >= 254:
                    continue
                step = 1.4142135623730951
            else:
                step = 1.0
            if c >= 253:
                if (vx - sx) * (vx - sx) + (vy - sy) * (vy - sy) > escape2:
                    continue
                if clearance[vy, vx] < clearance[uy, ux]:
                    continue  # the escape leads away from obstacles only
                f = inscribed_factor
            else:
                f = 1.0 + 3.0 * c / 252.0
            nd = du + step * f
            v = vy * w + vx
            if nd < dist.flat[v]:
                dist.flat[v] = nd
                parent.flat[v] = u
                key = nd
                if goal >= 0:
                    ex = vx - gx
                    ey = vy - gy
                    key = nd + math.sqrt(ex * ex + ey * ey)
                n = _heap_push(hk, hv, n, key, v)
    return 1 if goal < 0 else 0


@nb.njit(cache=True, nogil=True)
def _dijkstra(
    cost: np.ndarray,
    start: int,
    inscribed_factor: float,
    escape2: float,
    clearance: np.ndarray,
    dist: np.ndarray,
    parent: np.ndarray,
    targets: np.ndarray,
    ring: int,
    cap: int,
) -> int:
    """:func:`_search`'s Dijkstra (``goal`` < 0) with buckets of width 1 instead of its heap: the same
    ``dist`` and ``parent`` on every settled cell, the same return (1, or 2 when it stopped at the
    ``targets``), or -1 when a bucket would hold more than ``cap`` cells (the caller retries with more).

    ``ring`` (a power of 2) exceeds the largest step cost + 1, so bucket b's slot ``b % ring`` is free
    again before any step lands b + ``ring`` away. A cell meets its final parent while its bucket is
    still ahead: the neighbour whose step gives its distance with the least (distance, cell index)."""
    h, w = cost.shape
    dist.fill(np.inf)
    parent.fill(-1)
    distf = dist.reshape(-1)
    parentf = parent.reshape(-1)
    closed = np.zeros(h * w, dtype=np.uint8)  # 1 expanded, 2 a target not expanded yet
    left = 0
    for t in targets:
        if closed[t] == 0:
            closed[t] = 2
            left += 1
    mask = ring - 1
    bucket = np.empty((ring, cap), dtype=np.int64)
    count = np.zeros(ring, dtype=np.int64)
    sx = start % w
    sy = start // w
    distf[start] = 0.0
    bucket[0, 0] = start
    count[0] = 1
    pending = 1
    b = 0
    dxs = (1, -1, 0, 0, 1, 1, -1, -1)
    dys = (0, 0, 1, -1, 1, -1, 1, -1)
    while pending > 0:
        slot = b & mask
        i = 0
        while i < count[slot]:
            u = bucket[slot, i]
            i += 1
            if closed[u] == 1:
                continue  # a stale entry: the cell was expanded from a nearer bucket
            if closed[u] == 2:
                left -= 1
                if left == 0:
                    return 2  # every cell of this bucket and the ones before has its final figures
            closed[u] = 1
            ux = u % w
            uy = u // w
            du = distf[u]
            for k in range(8):
                vx = ux + dxs[k]
                vy = uy + dys[k]
                if vx < 0 or vy < 0 or vx >= w or vy >= h:
                    continue
                c = cost[vy, vx]
                if c >= 254:
                    continue
                if k >= 4:
                    # no corner cutting between two lethal cells
                    if cost[uy, vx] >= 254 and cost[vy, ux] >= 254:
                        continue
                    step = 1.4142135623730951
                else:
                    step = 1.0
                if c >= 253:
                    if (vx - sx) * (vx - sx) + (vy - sy) * (vy - sy) > escape2:
                        continue
                    if clearance[vy, vx] < clearance[uy, ux]:
                        continue  # the escape leads away from obstacles only
                    f = inscribed_factor
                else:
                    f = 1.0 + 3.0 * c / 252.0
                nd = du + step * f
                v = vy * w + vx
                dv = distf[v]
                if nd < dv:
                    distf[v] = nd
                    parentf[v] = u
                    s = int(nd) & mask
                    if count[s] == cap:
                        return -1
                    bucket[s, count[s]] = v
                    count[s] += 1
                    pending += 1
                elif nd == dv:
                    p = parentf[v]
                    dp = distf[p]
                    if du < dp or (du == dp and u < p):
                        parentf[v] = u  # the heap would have settled u first
        pending -= count[slot]
        count[slot] = 0
        b += 1
    return 1


@nb.njit(cache=True, nogil=True)
def _walled_off(
    cost: np.ndarray,
    start: int,
    escape2: float,
    clearance: np.ndarray,
    targets: np.ndarray,
    inner: np.ndarray,
) -> bool:
    """Whether no search from ``start`` can reach a cell of ``targets`` (flat indices), on any map
    that has these costs and clearances in the rectangle ``inner`` (x0, y0, x1, y1, half-open) and its
    one-cell border: True when every cell from which a target can be reached (a step at a time
    backwards, each step one that :func:`_search` would take forwards) lies inside ``inner`` and
    ``start`` is not among them. False when that set reaches the border or holds ``start``, which
    proves nothing. Its cost is that set's size: a goal walled off in a pocket costs the pocket."""
    h, w = cost.shape
    x0, y0, x1, y1 = inner[0], inner[1], inner[2], inner[3]
    sx = start % w
    sy = start // w
    seen = np.zeros(h * w, dtype=np.uint8)
    stack = np.empty(h * w, dtype=np.int64)
    n = 0
    for t in targets:
        if t == start:
            return False
        if seen[t] == 0:
            seen[t] = 1
            stack[n] = t
            n += 1
    dxs = (1, -1, 0, 0, 1, 1, -1, -1)
    dys = (0, 0, 1, -1, 1, -1, 1, -1)
    while n > 0:
        n -= 1
        v = stack[n]
        vx = v % w
        vy = v // w
        c = cost[vy, vx]
        if c >= 254:
            continue  # never entered: no search steps through it
        if c >= 253 and (vx - sx) * (vx - sx) + (vy - sy) * (vy - sy) > escape2:
            continue  # an inscribed cell beyond the start's escape: never entered either
        if vx < x0 or vy < y0 or vx >= x1 or vy >= y1:
            return False  # its neighbours' costs are not known to be the map's
        for k in range(8):
            ux = vx - dxs[k]
            uy = vy - dys[k]
            if ux < 0 or uy < 0 or ux >= w or uy >= h:
                continue  # beyond the grid's own edge (``inner`` meets it there)
            u = uy * w + ux
            if seen[u]:
                continue
            # the step u -> v, as _search takes it
            if k >= 4 and cost[uy, vx] >= 254 and cost[vy, ux] >= 254:
                continue
            if c >= 253 and clearance[vy, vx] < clearance[uy, ux]:
                continue
            if u == start:
                return False
            seen[u] = 1
            stack[n] = u
            n += 1
    return True


@nb.njit(cache=True, nogil=True)
def _trace_cells(parent: np.ndarray, goal: int) -> np.ndarray:
    n = 1
    p = parent[goal]
    while p >= 0:
        n += 1
        p = parent[p]
    out = np.empty(n, dtype=np.int64)
    k = n - 1
    c = goal
    while k >= 0:
        out[k] = c
        c = parent[c]
        k -= 1
    return out


@nb.njit(cache=True, nogil=True)
def _trace_path(parent: np.ndarray, goal: int, w: int, geo: np.ndarray) -> np.ndarray:
    """[M, 2] the cell centres (``GridMap.cell_to_world`` in frame ``geo``, ``w`` columns) of the
    path :func:`_trace_cells` gives, from the search's start to ``goal``."""
    cells = _trace_cells(parent, goal)
    out = np.empty((cells.shape[0], 2))
    for k in range(cells.shape[0]):
        out[k, 0], out[k, 1] = cell_centre(geo, cells[k] % w, cells[k] // w)
    return out
