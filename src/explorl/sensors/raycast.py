"""Ray casting on occupancy grids (numba): exact grid traversal (Amanatides & Woo, 1987).

All kernels work in the grid frame: positions in cell units relative to the map origin (call
``GridMap.world_to_grid``), angles relative to the grid x axis, ``solid`` a uint8 [H, W] mask. Cells
outside the grid are solid. A ray that starts in a solid cell has range 0; a ray that hits nothing
within ``max_range`` returns ``max_range`` exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True)
def cast_ray(solid: np.ndarray, gx: float, gy: float, dx: float, dy: float, max_t: float) -> float:
    """Distance in cell units along the unit direction (dx, dy) to the first solid cell (<= max_t)."""
    h, w = solid.shape
    ix = math.floor(gx)
    iy = math.floor(gy)
    if ix < 0 or iy < 0 or ix >= w or iy >= h or solid[iy, ix]:
        return 0.0
    inf = 1e30
    if dx > 0.0:
        step_x = 1
        t_dx = 1.0 / dx
        t_x = (ix + 1 - gx) * t_dx
    elif dx < 0.0:
        step_x = -1
        t_dx = -1.0 / dx
        t_x = (gx - ix) * t_dx
    else:
        step_x = 0
        t_dx = inf
        t_x = inf
    if dy > 0.0:
        step_y = 1
        t_dy = 1.0 / dy
        t_y = (iy + 1 - gy) * t_dy
    elif dy < 0.0:
        step_y = -1
        t_dy = -1.0 / dy
        t_y = (gy - iy) * t_dy
    else:
        step_y = 0
        t_dy = inf
        t_y = inf
    while True:
        if t_x < t_y:
            t = t_x
            t_x += t_dx
            ix += step_x
        else:
            t = t_y
            t_y += t_dy
            iy += step_y
        if t >= max_t:
            return max_t
        if ix < 0 or iy < 0 or ix >= w or iy >= h or solid[iy, ix]:
            return t


@njit(cache=True, nogil=True)
def cast_fan(
    solid: np.ndarray,
    gx: float,
    gy: float,
    heading: float,
    rel_angles: np.ndarray,
    max_t: float,
    out: np.ndarray,
) -> None:
    """Ranges (cell units) of rays at ``heading + rel_angles`` from (gx, gy) into ``out``."""
    for i in range(rel_angles.shape[0]):
        a = heading + rel_angles[i]
        out[i] = cast_ray(solid, gx, gy, math.cos(a), math.sin(a), max_t)


@njit(cache=True, parallel=True)
def cast_fans(
    solid: np.ndarray, poses: np.ndarray, rel_angles: np.ndarray, max_t: float, out: np.ndarray
) -> None:
    """Batch of fans: ``poses`` [N, 3] (gx, gy, heading) -> ``out`` [N, B] (cell units)."""
    for k in prange(poses.shape[0]):
        cast_fan(solid, poses[k, 0], poses[k, 1], poses[k, 2], rel_angles, max_t, out[k])


@njit(cache=True, nogil=True)
def segments_clear(solid: np.ndarray, gx: float, gy: float, targets: np.ndarray, out: np.ndarray) -> None:
    """``out[i]`` = 1 when the straight segment from (gx, gy) to ``targets[i]`` crosses no solid cell."""
    for i in range(targets.shape[0]):
        tx = targets[i, 0] - gx
        ty = targets[i, 1] - gy
        d = math.sqrt(tx * tx + ty * ty)
        if d == 0.0:
            out[i] = 1
            continue
        t = cast_ray(solid, gx, gy, tx / d, ty / d, d)
        out[i] = 1 if t >= d else 0


@njit(cache=True, nogil=True)
def _in_view(
    solid: np.ndarray,
    px: float,
    py: float,
    gx: float,
    gy: float,
    c: float,
    s: float,
    max_depth: float,
    tan_half: float,
    occlusion: bool,
    stop_short: float,
) -> bool:
    dx = px - gx
    dy = py - gy
    depth = c * dx + s * dy
    if depth <= 0.0 or depth > max_depth:
        return False
    if abs(-s * dx + c * dy) > depth * tan_half:
        return False
    if occlusion:
        d = math.sqrt(dx * dx + dy * dy)
        t_max = d - stop_short
        if t_max > 0.0 and cast_ray(solid, gx, gy, dx / d, dy / d, t_max) < t_max:
            return False
    return True


@njit(cache=True, nogil=True)
def points_in_view(
    solid: np.ndarray,
    points: np.ndarray,
    gx: float,
    gy: float,
    c: float,
    s: float,
    max_depth: float,
    tan_half: float,
    occlusion: bool,
    stop_short: float,
    out: np.ndarray,
) -> int:
    """Indices (written to ``out``) of ``points`` [N, 2] in a camera's view; returns how many.

    The camera sits at (gx, gy) facing (c, s) (cosine and sine of its heading): a point is in view when
    0 < depth <= ``max_depth`` along the axis and inside the half-angle whose tangent is ``tan_half``;
    with ``occlusion``, the segment to it, stopped ``stop_short`` before the point, must cross no solid
    cell. Grid frame, cell units.
    """
    n = 0
    for i in range(points.shape[0]):
        if _in_view(
            solid, points[i, 0], points[i, 1], gx, gy, c, s, max_depth, tan_half, occlusion, stop_short
        ):
            out[n] = i
            n += 1
    return n


@njit(cache=True, nogil=True)
def bucketed_points_in_view(
    solid: np.ndarray,
    points: np.ndarray,
    start: np.ndarray,
    items: np.ndarray,
    bucket: float,
    ox: float,
    oy: float,
    nbx: int,
    nby: int,
    gx: float,
    gy: float,
    c: float,
    s: float,
    max_depth: float,
    tan_half: float,
    occlusion: bool,
    stop_short: float,
    out: np.ndarray,
) -> int:
    """:func:`points_in_view` over the points of the buckets near the camera only, the same indices in
    the same (ascending) order. ``points`` are bucketed by ``floor((p - (ox, oy)) / bucket)`` (cell units,
    ``nbx`` x ``nby`` buckets), bucket ``b`` holding ``items[start[b]:start[b + 1]]`` in ascending
    order. A point in view lies in the triangle of the camera and the two far corners of the view
    (depth ``max_depth``, lateral offset ``+-max_depth * tan_half``), so only the buckets that meet
    that triangle's bounding box (one cell wider on every side) are read."""
    fx = gx + max_depth * c
    fy = gy + max_depth * s
    lx = max_depth * tan_half * abs(s)  # the far corners' offsets from (fx, fy)
    ly = max_depth * tan_half * abs(c)
    x_lo = min(gx, fx - lx) - 1.0
    x_hi = max(gx, fx + lx) + 1.0
    y_lo = min(gy, fy - ly) - 1.0
    y_hi = max(gy, fy + ly) + 1.0
    bx0 = max(int((x_lo - ox) // bucket), 0)
    bx1 = min(int((x_hi - ox) // bucket), nbx - 1)
    by0 = max(int((y_lo - oy) // bucket), 0)
    by1 = min(int((y_hi - oy) // bucket), nby - 1)
    n = 0
    for by in range(by0, by1 + 1):
        for bx in range(bx0, bx1 + 1):
            b = by * nbx + bx
            for k in range(start[b], start[b + 1]):
                i = items[k]
                if _in_view(
                    solid,
                    points[i, 0],
                    points[i, 1],
                    gx,
                    gy,
                    c,
                    s,
                    max_depth,
                    tan_half,
                    occlusion,
                    stop_short,
                ):
                    out[n] = i
                    n += 1
    out[:n].sort()
    return n


# -- brute-force references (tests only): intersect the ray with every solid cell --------------------------
def _ray_box_entry(gx: float, gy: float, dx: float, dy: float, x0: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """Entry distance of a ray into unit boxes [x0, x0+1) x [y0, y0+1) (inf when missed)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        if dx != 0.0:
            tx1, tx2 = (x0 - gx) / dx, (x0 + 1 - gx) / dx
            tmin_x, tmax_x = np.minimum(tx1, tx2), np.maximum(tx1, tx2)
        else:
            inside = (gx >= x0) & (gx < x0 + 1)
            tmin_x = np.where(inside, -np.inf, np.inf)
            tmax_x = np.where(inside, np.inf, -np.inf)
        if dy != 0.0:
            ty1, ty2 = (y0 - gy) / dy, (y0 + 1 - gy) / dy
            tmin_y, tmax_y = np.minimum(ty1, ty2), np.maximum(ty1, ty2)
        else:
            inside = (gy >= y0) & (gy < y0 + 1)
            tmin_y = np.where(inside, -np.inf, np.inf)
            tmax_y = np.where(inside, np.inf, -np.inf)
    t_enter = np.maximum(tmin_x, tmin_y)
    t_exit = np.minimum(tmax_x, tmax_y)
    hit = (t_exit > t_enter) & (t_exit > 0)
    return np.where(hit, np.maximum(t_enter, 0.0), np.inf)


def cast_ray_bruteforce(solid: np.ndarray, gx: float, gy: float, dx: float, dy: float, max_t: float) -> float:
    """Reference for :func:`cast_ray`: min entry distance over all solid cells and the grid border."""
    h, w = solid.shape
    if not (0 <= gx < w and 0 <= gy < h) or solid[math.floor(gy), math.floor(gx)]:
        return 0.0
    iy, ix = np.nonzero(solid)
    t = _ray_box_entry(gx, gy, dx, dy, ix.astype(np.float64), iy.astype(np.float64))
    best = float(t.min()) if t.size else math.inf
    # leaving the grid counts as a hit
    with np.errstate(divide="ignore"):
        tx = ((w - gx) / dx) if dx > 0 else ((-gx) / dx if dx < 0 else math.inf)
        ty = ((h - gy) / dy) if dy > 0 else ((-gy) / dy if dy < 0 else math.inf)
    best = min(best, tx, ty)
    return min(best, max_t)
