"""Frontier detection, clustering and per-point measures on an occupancy grid (vectorised).

A frontier cell is an unknown cell with a free 4-neighbour. Frontier cells are grouped into centroids
by mean-shift (flat kernel, bandwidth 1.5 m, as the original's scikit-learn filter) or by 8-connected
components (as explore_lite). Information gain and novelty are counted in a disc around a point.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from explorl.core.types import CellState
from explorl.world.gridmap import GridMap


def frontier_mask(grid: GridMap) -> np.ndarray:
    """bool [H, W]: unknown cells with at least one free 4-neighbour."""
    free = grid.data == CellState.FREE
    near_free = np.zeros_like(free)
    near_free[1:, :] |= free[:-1, :]
    near_free[:-1, :] |= free[1:, :]
    near_free[:, 1:] |= free[:, :-1]
    near_free[:, :-1] |= free[:, 1:]
    return (grid.data == CellState.UNKNOWN) & near_free


def frontier_points(grid: GridMap) -> np.ndarray:
    """World (map-frame) coordinates [N, 2] of the frontier cell centres."""
    iy, ix = np.nonzero(frontier_mask(grid))
    x, y = grid.cell_to_world(ix, iy)
    return np.column_stack([x, y])


@dataclass(frozen=True)
class Cluster:
    centre: np.ndarray
    """(x, y) [m]"""
    size: int
    """frontier cells in the cluster"""
    members: np.ndarray
    """(x, y) [M, 2] of its frontier cells"""


@nb.njit(cache=True, nogil=True)
def _shift_seeds(
    points: np.ndarray, seeds: np.ndarray, bw2: float, max_iter: int, tol: float, y_sorted: bool = False
) -> np.ndarray:
    """Move each seed to the mean of the points within the bandwidth until it stops; returns counts.

    With ``y_sorted`` (the points' y never decreases with their index: a map's frontier cells in
    raster order, when the map is not turned), each mean sums only the run of points whose y lies
    within 1.01 bandwidths of the seed's, found by bisection: every point within the bandwidth is in
    it, in the same order, so the sums are the whole scan's bit for bit (a seed then costs what its
    rows of points do, not what the map's frontier does)."""
    n = points.shape[0]
    counts = np.zeros(seeds.shape[0], dtype=np.int64)
    ys = np.ascontiguousarray(points[:, 1])
    reach = 1.01 * math.sqrt(bw2)
    for s in range(seeds.shape[0]):
        cx = seeds[s, 0]
        cy = seeds[s, 1]
        cnt = 0
        for _ in range(max_iter):
            sx = 0.0
            sy = 0.0
            cnt = 0
            i0, i1 = 0, n
            if y_sorted:
                i0 = np.searchsorted(ys, cy - reach, side="left")
                i1 = np.searchsorted(ys, cy + reach, side="right")
            for i in range(i0, i1):
                dx = points[i, 0] - cx
                dy = points[i, 1] - cy
                if dx * dx + dy * dy <= bw2:
                    sx += points[i, 0]
                    sy += points[i, 1]
                    cnt += 1
            if cnt == 0:
                break
            nx = sx / cnt
            ny = sy / cnt
            moved = abs(nx - cx) + abs(ny - cy)
            cx = nx
            cy = ny
            if moved < tol:
                break
        seeds[s, 0] = cx
        seeds[s, 1] = cy
        counts[s] = cnt
    return counts


@nb.njit(cache=True, nogil=True)
def _merge_seeds(seeds: np.ndarray, order: np.ndarray, counts: np.ndarray, bw2: float) -> np.ndarray:
    """Indices of the seeds kept, in ``order`` (most points first): a seed with points is kept unless
    a kept one lies within the bandwidth (squared distance <= ``bw2``)."""
    kept = np.empty(len(order), dtype=np.int64)
    n = 0
    for i in order:
        if counts[i] == 0:
            continue
        far = True
        for j in range(n):
            dx = seeds[i, 0] - seeds[kept[j], 0]
            dy = seeds[i, 1] - seeds[kept[j], 1]
            if dx * dx + dy * dy <= bw2:
                far = False
                break
        if far:
            kept[n] = i
            n += 1
    return kept[:n]


def mean_shift(points: np.ndarray, bandwidth: float, max_iter: int = 50) -> list[Cluster]:
    """Flat-kernel mean-shift with bin seeding (scikit-learn's algorithm; numba).

    Seeds are the centres of occupied ``bandwidth``-sized bins; each seed moves to the mean of the
    points within ``bandwidth`` until it stops; converged seeds closer than ``bandwidth`` merge (the
    one with more points wins); every point is assigned to its nearest centre.
    """
    if len(points) == 0:
        return []
    pts = np.ascontiguousarray(points, dtype=np.float64)
    seeds = _bin_seeds(pts, bandwidth)
    bw2 = bandwidth * bandwidth
    y_sorted = bool(np.all(pts[1:, 1] >= pts[:-1, 1]))
    counts = _shift_seeds(pts, seeds, bw2, max_iter, 1e-3 * bandwidth, y_sorted)
    cs = np.ascontiguousarray(seeds[_merge_seeds(seeds, np.argsort(-counts, kind="stable"), counts, bw2)])
    owner = _nearest_centre(pts, cs)
    sizes = np.bincount(owner, minlength=len(cs))
    # each cluster's members in the points' order (a stable sort by owner, not a mask per cluster)
    members = np.split(pts[np.argsort(owner, kind="stable")], np.cumsum(sizes)[:-1])
    return [Cluster(cs[k].copy(), int(sizes[k]), members[k]) for k in range(len(cs)) if sizes[k] > 0]


def _bin_seeds(pts: np.ndarray, bandwidth: float) -> np.ndarray:
    """``np.unique(np.round(pts / bandwidth), axis=0) * bandwidth``, the same rows in the same
    (lexicographic) order, from a 1-D unique of one integer key per point (the row-wise unique sorts
    rows as records: 1.6 ms for 1,400 points, most of the seeding)."""
    r = np.round(pts / bandwidth)
    k = r.astype(np.int64)
    lo = k.min(axis=0)
    span = int(k[:, 1].max() - lo[1]) + 1
    u = np.unique((k[:, 0] - lo[0]) * span + (k[:, 1] - lo[1]))
    rows = np.column_stack([u // span + lo[0], u % span + lo[1]]).astype(np.float64)
    return np.ascontiguousarray(rows * bandwidth)


@nb.njit(cache=True, nogil=True)
def _nearest_centre(points: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """For each point, the index of its nearest centre (squared distance dx * dx + dy * dy; the first
    on a tie): numpy's ``argmin(((p[:, None] - c[None]) ** 2).sum(-1), axis=1)`` bit for bit, without
    its [N, K, 2] intermediate."""
    out = np.empty(points.shape[0], dtype=np.int64)
    for i in range(points.shape[0]):
        best = np.inf
        arg = 0
        for k in range(centres.shape[0]):
            dx = points[i, 0] - centres[k, 0]
            dy = points[i, 1] - centres[k, 1]
            d = dx * dx + dy * dy
            if d < best:
                best = d
                arg = k
        out[i] = arg
    return out


@nb.njit(cache=True, nogil=True)
def _frontier_labels(
    data: np.ndarray, unknown: int, free: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The frontier cells (:func:`frontier_mask`) in raster order as (iy, ix, label) and the number of
    8-connected groups; groups are numbered from 0 in the order the raster scan first meets them, as
    ``scipy.ndimage.label`` numbers them (from 1). One pass for the mask, one flood fill per group."""
    h, w = data.shape
    lab = np.full((h, w), -2, dtype=np.int32)  # -2: no frontier cell, -1: a frontier cell not yet labelled
    n_cells = 0
    for y in range(h):
        for x in range(w):
            if data[y, x] == unknown and (
                (y > 0 and data[y - 1, x] == free)
                or (y < h - 1 and data[y + 1, x] == free)
                or (x > 0 and data[y, x - 1] == free)
                or (x < w - 1 and data[y, x + 1] == free)
            ):
                lab[y, x] = -1
                n_cells += 1
    stack = np.empty(n_cells, dtype=np.int64)
    n = 0
    for y in range(h):
        for x in range(w):
            if lab[y, x] != -1:
                continue
            lab[y, x] = n
            top = 0
            stack[top] = y * w + x
            top += 1
            while top:
                top -= 1
                cy, cx = divmod(stack[top], w)
                for yy in range(max(cy - 1, 0), min(cy + 2, h)):
                    for xx in range(max(cx - 1, 0), min(cx + 2, w)):
                        if lab[yy, xx] == -1:
                            lab[yy, xx] = n
                            stack[top] = yy * w + xx
                            top += 1
            n += 1
    iy = np.empty(n_cells, dtype=np.int64)
    ix = np.empty(n_cells, dtype=np.int64)
    out = np.empty(n_cells, dtype=np.int64)
    k = 0
    for y in range(h):
        for x in range(w):
            if lab[y, x] >= 0:
                iy[k] = y
                ix[k] = x
                out[k] = lab[y, x]
                k += 1
    return iy, ix, out, n


def frontier_components(grid: GridMap, min_cells: int = 1) -> tuple[list[Cluster], np.ndarray]:
    """:func:`connected_frontiers` and :func:`frontier_points` from one compiled pass over the map:
    (the groups of at least ``min_cells`` cells, every frontier cell's centre [N, 2] in raster order)."""
    iy, ix, lab, n = _frontier_labels(grid.data, int(CellState.UNKNOWN), int(CellState.FREE))
    x, y = grid.cell_to_world(ix, iy)
    xy = np.column_stack([x, y])
    if n == 0:
        return [], xy
    sizes = np.bincount(lab, minlength=n)
    mx = np.bincount(lab, weights=x, minlength=n) / sizes
    my = np.bincount(lab, weights=y, minlength=n) / sizes
    d2 = (x - mx[lab]) ** 2 + (y - my[lab]) ** 2
    # every group's cells in one sort (stable: in raster order within a group, as np.nonzero gives them)
    # instead of a scan of all cells per group, which grew with groups x cells on a big map
    order = np.argsort(lab, kind="stable")
    bounds = np.concatenate(([0], np.cumsum(sizes)))
    out = []
    for k in np.nonzero(sizes >= min_cells)[0]:
        sel = order[bounds[k] : bounds[k + 1]]
        j = sel[np.argmin(d2[sel])]
        out.append(Cluster(xy[j].copy(), int(sizes[k]), xy[sel]))
    return out, xy


def connected_frontiers(grid: GridMap, min_cells: int = 1) -> list[Cluster]:
    """8-connected groups of frontier cells; centre = the group's frontier cell nearest its mean."""
    return frontier_components(grid, min_cells)[0]


@functools.lru_cache(maxsize=64)
def _disc_offsets(radius_cells: float) -> tuple[np.ndarray, np.ndarray]:
    """(dx, dy) int64 of the cells within ``radius_cells`` of a cell (cached: read-only arrays)."""
    r = math.floor(radius_cells)
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    keep = dx * dx + dy * dy <= radius_cells * radius_cells
    out = dx[keep].astype(np.int64), dy[keep].astype(np.int64)
    for a in out:
        a.flags.writeable = False
    return out


def count_in_disc(
    grid: GridMap, points: np.ndarray, radius_m: float, value: int = CellState.UNKNOWN
) -> tuple[np.ndarray, int]:
    """(cells of ``grid`` holding ``value`` within ``radius_m`` of each point [N], cells in the disc);
    outside the grid counts 0. A compiled loop over the discs' cells only (a decision recounts one
    candidate's disc many times; a mask of the whole map per call cost what the map does)."""
    dx, dy = _disc_offsets(radius_m / grid.resolution)
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64), len(dx)
    cx, cy = grid.world_to_cell(points[:, 0], points[:, 1])
    out = np.empty(len(cx), dtype=np.int64)
    _count_in_discs(grid.data, int(value), cx, cy, dx, dy, out)
    return out, len(dx)


@nb.njit(cache=True, nogil=True)
def _count_in_discs(
    data: np.ndarray, value: int, cx: np.ndarray, cy: np.ndarray, dx: np.ndarray, dy: np.ndarray,
    out: np.ndarray,
) -> None:  # fmt: skip
    h, w = data.shape
    for i in range(cx.shape[0]):
        n = 0
        for k in range(dx.shape[0]):
            x = cx[i] + dx[k]
            y = cy[i] + dy[k]
            if 0 <= x < w and 0 <= y < h and data[y, x] == value:
                n += 1
        out[i] = n


def information_gain(grid: GridMap, points: np.ndarray, radius_m: float = 1.0) -> np.ndarray:
    """Unknown cells within ``radius_m`` of each point times the cell area [m^2] (the original's gain)."""
    n, _ = count_in_disc(grid, points, radius_m)
    return n * grid.resolution**2


def novelty(grid: GridMap, points: np.ndarray, radius_m: float = 0.5) -> np.ndarray:
    """Fraction of unknown cells within ``radius_m`` of each point (ExplORB's sigma_f)."""
    n, total = count_in_disc(grid, points, radius_m)
    return n / max(total, 1)
