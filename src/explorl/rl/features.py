"""Per-candidate features of a frontier decision, in physical units: what the env observes (scaled
to [0, 1]) and what the learned selector scores.

Everything is relative to the robot's estimated pose and map; nothing reads the ground truth. The
features are chosen so that the hand-written rules are expressible as a weighted sum: ``nearest`` is
``-path_distance``, explore_lite's cost is ``3 path_distance - size``, greedy_gain is ``gain``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba as nb
import numpy as np

from explorl.core.types import wrap_angle
from explorl.decision.base import Candidate, DecisionContext
from explorl.decision.candidates import FrontierConfig

FEATURES = (
    "path_distance",
    "size",
    "gain",
    "novelty",
    "heading_change",
    "arrival_turn",
    "visits",
    "isolation",
    "detour",
    "explore_lite_cost",
    "gain_rate",
    "dopt",
)
"""per-candidate features, in this order"""

UNITS = ("m", "m", "m^2", "fraction", "rad", "rad", "goals", "m", "m", "m", "m^2/m", "fraction")

EXPLORE_LITE_POTENTIAL_SCALE = 3.0
"""explore_lite's launch default: cost = 3.0 x distance - 1.0 x frontier size (metres)"""

ISOLATION_CAP_M = 20.0
"""the isolation of a lone candidate (no other candidate to measure to)"""


def candidate_features(
    ctx: DecisionContext,
    goals: Sequence[np.ndarray] = (),
    dopt: np.ndarray | None = None,
    visit_radius_m: float = 1.0,
) -> np.ndarray:
    """``[n_candidates, len(FEATURES)]`` float64, in :data:`UNITS`.

    - ``path_distance``: planned path length from the robot; ``size``: frontier length (cells of the
      cluster x resolution); ``gain``: unknown area within 1 m; ``novelty``: unknown fraction within
      0.5 m;
    - ``heading_change``: |turn| from the robot's heading to the first metre of the path;
    - ``arrival_turn``: the turn at the goal to face the frontier's centroid (the executor's arrival
      turn, beyond its 0.26 rad tolerance) from the heading of the path's last half metre;
    - ``visits``: earlier goals (``goals``) within ``visit_radius_m`` of the centroid;
    - ``isolation``: straight-line distance from the centroid to the nearest other candidate's (a
      lone frontier left behind is a later detour), capped at 20 m;
    - ``detour``: path length minus the straight-line distance to the goal;
    - ``explore_lite_cost``: ``3 path_distance - size`` (explore_lite's cost, lower is better);
    - ``gain_rate``: gain per metre of path, ``gain / (path_distance + 1 m)``;
    - ``dopt``: ExplORB's rate score over the decision's largest (``dopt``, or 0 when not given).
    """
    cands = ctx.candidates
    n = len(cands)
    out = np.zeros((n, len(FEATURES)))
    if n == 0:
        return out
    res = ctx.grid.resolution
    cen = np.array([c.centroid for c in cands], float).reshape(n, 2)
    dist = np.array([c.path_length for c in cands], float)
    size = np.array([c.size for c in cands], float) * res
    out[:, 0] = dist
    out[:, 1] = size
    out[:, 2] = [c.gain for c in cands]
    out[:, 3] = [c.novelty for c in cands]
    out[:, 4] = [heading_change(ctx, c) for c in cands]
    out[:, 5] = [arrival_turn(c) for c in cands]
    if len(goals):
        g = np.asarray(goals, float).reshape(-1, 2)
        d = np.hypot(cen[:, None, 0] - g[None, :, 0], cen[:, None, 1] - g[None, :, 1])
        out[:, 6] = np.count_nonzero(d <= visit_radius_m, axis=1)
    if n > 1:
        pair = np.hypot(cen[:, None, 0] - cen[None, :, 0], cen[:, None, 1] - cen[None, :, 1])
        np.fill_diagonal(pair, np.inf)
        out[:, 7] = np.minimum(pair.min(axis=1), ISOLATION_CAP_M)
    else:
        out[:, 7] = ISOLATION_CAP_M
    out[:, 8] = np.maximum(dist - np.array([c.euclidean_distance for c in cands]), 0.0)
    out[:, 9] = EXPLORE_LITE_POTENTIAL_SCALE * dist - size
    out[:, 10] = out[:, 2] / (dist + 1.0)
    if dopt is not None:
        out[:, 11] = dopt
    return out


SELECTOR_FEATURES = (*FEATURES, "continuation", "tour_rest", "pocket")
"""what the learned selector scores: :data:`FEATURES`, ``continuation``, ``tour_rest`` and ``pocket``
(the env's observation stays :data:`FEATURES`)"""

POCKET_RADIUS_M = 3.0
"""how far from a frontier's centroid :func:`pocket` counts the unknown region behind it"""


def tour_rest(goals: np.ndarray, path_distance: np.ndarray) -> np.ndarray:
    """For each candidate, the length [m] of the greedy nearest-neighbour tour that starts at its goal
    and visits every other candidate's goal: what is left to drive after going there first.

    The distance between two goals is the larger of two lower bounds of the path between them: the
    straight line, and the difference of their path distances from the robot (the triangle
    inequality). Ties go to the lower index. ``O(n^3)`` in a numba loop (100 candidates: ~2 ms, 300:
    ~35 ms; the vectorised numpy version took 5 and 86 ms).
    """
    n = len(goals)
    if n < 2:
        return np.zeros(n)
    g = np.asarray(goals, float).reshape(n, 2)
    d = np.asarray(path_distance, float)
    dd = np.hypot(g[:, None, 0] - g[None, :, 0], g[:, None, 1] - g[None, :, 1])
    return _greedy_tours(np.ascontiguousarray(np.maximum(dd, np.abs(d[:, None] - d[None, :]))))


@nb.njit(cache=True, nogil=True)
def _greedy_tours(dd: np.ndarray) -> np.ndarray:
    """The length of the greedy nearest-neighbour tour from every node over distances ``dd`` [n, n]
    (ties, and a row of nothing but inf: the lower index)."""
    n = dd.shape[0]
    out = np.zeros(n)
    left = np.empty(n, dtype=np.int64)
    for s in range(n):
        m = 0
        for k in range(n):
            if k != s:
                left[m] = k
                m += 1
        cur = s
        total = 0.0
        while m > 0:  # the nodes not yet visited are left[:m], in no order
            j = 0
            for i in range(1, m):
                a, b = dd[cur, left[i]], dd[cur, left[j]]
                if a < b or (a == b and left[i] < left[j]):
                    j = i
            total += dd[cur, left[j]]
            cur = left[j]
            m -= 1
            left[j] = left[m]
        out[s] = total
    return out


def pocket(ctx: DecisionContext, radius_m: float = POCKET_RADIUS_M) -> np.ndarray:
    """For each candidate, the unknown area [m^2] within ``radius_m`` of its centroid that is connected
    (4-neighbours, through unknown cells) to the unknown cells within two cells of the centroid: the
    size of the unexplored pocket behind the frontier, as far as the radius reaches (a closet reads a
    few m^2, an open wing the half disc, ~14 m^2 at 3 m). Walls and free cells already mapped bound
    it; an unmapped wall does not, so it is an upper bound of the pocket's real size."""
    g = ctx.grid
    cen = np.array([c.centroid for c in ctx.candidates], float).reshape(-1, 2)
    gx, gy = g.world_to_grid(cen[:, 0], cen[:, 1])
    cells = np.column_stack([np.floor(gx), np.floor(gy)]).astype(np.int64)
    rc = max(1, round(radius_m / g.resolution))
    return _pocket_cells(g.data, cells, rc) * g.resolution**2  # any layout: a window is not copied


@nb.njit(cache=True, nogil=True)
def _pocket_cells(data: np.ndarray, cells: np.ndarray, rc: int) -> np.ndarray:
    """Unknown (-1) cells within ``rc`` cells of each of ``cells`` [n, 2] (ix, iy) reached by a 4-connected
    flood fill through unknown cells from the unknown cells within two cells of it (a count per row)."""
    h, w = data.shape
    side = 2 * rc + 1
    out = np.zeros(cells.shape[0])
    seen = np.zeros((side, side), dtype=np.uint8)
    qx = np.empty(side * side, dtype=np.int64)
    qy = np.empty(side * side, dtype=np.int64)
    for k in range(cells.shape[0]):
        cx, cy = cells[k, 0], cells[k, 1]
        seen[:] = 0
        n = 0
        for dy in range(-2, 3):
            for dx in range(-2, 3):
                x, y = cx + dx, cy + dy
                if 0 <= x < w and 0 <= y < h and data[y, x] == -1:
                    seen[dy + rc, dx + rc] = 1
                    qx[n], qy[n] = x, y
                    n += 1
        i = 0
        while i < n:
            x, y = qx[i], qy[i]
            i += 1
            for j in range(4):
                nx = x + (1 if j == 0 else -1 if j == 1 else 0)
                ny = y + (1 if j == 2 else -1 if j == 3 else 0)
                ex, ey = nx - cx, ny - cy
                if ex * ex + ey * ey > rc * rc or not (0 <= nx < w and 0 <= ny < h):
                    continue
                if seen[ey + rc, ex + rc] or data[ny, nx] != -1:
                    continue
                seen[ey + rc, ex + rc] = 1
                qx[n], qy[n] = nx, ny
                n += 1
        out[k] = n
    return out


UNKNOWN_COUNTS = ("disc", "connected")
"""how the learned selector counts ``gain`` and ``novelty``: every unknown cell of the disc (the
candidate's own fields, ExplORB's count) or only the unknown cells connected to the frontier
(:func:`connected_counts`)"""
GAIN_RADIUS_M = FrontierConfig.gain_radius_m
NOVELTY_RADIUS_M = FrontierConfig.novelty_radius_m
"""the discs of ``gain`` and ``novelty`` (the candidates' defaults: 1 m and 0.5 m)"""


def connected_counts(ctx: DecisionContext, feats: np.ndarray) -> None:
    """Recount ``gain``, ``novelty`` and ``gain_rate`` of a :data:`FEATURES` matrix in place with
    :func:`pocket`'s flood fill: ``gain`` the unknown area within 1 m connected to the frontier,
    ``novelty`` the same within 0.5 m as a fraction of that disc, ``gain_rate`` gain per metre of path.

    A disc counts every unknown cell, also those behind a mapped wall. On the SLAM map twice as many
    candidates have >= 0.1 m^2 of such cells in their 1 m disc as on the true map (15.7 against 7.6 %,
    docs/learned.md), and weights found on the disc counts lost their value with SLAM on (``novelty``
    3.6 % -> -0.4 %, ``gain_rate`` 5.1 % -> 0.2 %); connected counts stop at the walls the map holds,
    as ``pocket`` does, which kept its value."""
    if not len(feats):
        return
    gain = pocket(ctx, GAIN_RADIUS_M)
    disc = math.pi * NOVELTY_RADIUS_M**2
    feats[:, FEATURES.index("gain")] = gain
    feats[:, FEATURES.index("novelty")] = np.minimum(pocket(ctx, NOVELTY_RADIUS_M) / disc, 1.0)
    feats[:, FEATURES.index("gain_rate")] = gain / (feats[:, FEATURES.index("path_distance")] + 1.0)


def selector_features(
    ctx: DecisionContext,
    goals: Sequence[np.ndarray] = (),
    visit_radius_m: float = 1.0,
    unknown_counts: str = "disc",
) -> np.ndarray:
    """``[n_candidates, len(SELECTOR_FEATURES)]``: :func:`candidate_features` (without ExplORB's
    score; ``gain``, ``novelty`` and ``gain_rate`` recounted by :func:`connected_counts` when
    ``unknown_counts`` is ``'connected'``) and ``continuation``: 1 for a candidate whose goal lies
    within ``visit_radius_m`` of the goal the robot is driving to (``ctx.last_goal``, set when a
    decision replaces a goal under way: a fixed-rate re-decision), else 0; ``tour_rest``
    (:func:`tour_rest`); ``pocket`` (:func:`pocket`)."""
    base = candidate_features(ctx, goals, None, visit_radius_m)
    if unknown_counts == "connected":
        connected_counts(ctx, base)
    elif unknown_counts != "disc":
        raise ValueError(f"unknown_counts: {unknown_counts!r} is not one of {', '.join(UNKNOWN_COUNTS)}")
    extra = np.zeros((len(base), 3))
    if len(base):
        g = np.array([c.goal for c in ctx.candidates], float).reshape(-1, 2)
        if ctx.last_goal is not None:
            lg = np.asarray(ctx.last_goal, float)
            extra[:, 0] = np.hypot(g[:, 0] - lg[0], g[:, 1] - lg[1]) <= visit_radius_m
        extra[:, 1] = tour_rest(g, base[:, FEATURES.index("path_distance")])
        extra[:, 2] = pocket(ctx)
    return np.hstack([base, extra])


ARRIVAL_TOLERANCE_RAD = 0.26
"""the executor's yaw tolerance of the arrival turn (``NavigationConfig.goal_yaw_tolerance_rad``)"""


def arrival_turn(c: Candidate) -> float:
    """The turn at the goal to face the centroid, beyond the tolerance [rad] (0 when the goal is the
    centroid: the executor does not turn to a point it stands on)."""
    p = c.path
    look = np.asarray(c.centroid, float) - p[-1] if len(p) else np.zeros(2)
    if len(p) < 2 or float(np.hypot(*look)) < 0.1:
        return 0.0
    back = _last_beyond(p, 0.5)  # the last point at least 0.5 m from the goal
    d = p[-1] - p[max(back, 0)]
    if not np.any(d):
        return 0.0
    turn = abs(wrap_angle(math.atan2(float(look[1]), float(look[0])) - math.atan2(float(d[1]), float(d[0]))))
    return max(0.0, turn - ARRIVAL_TOLERANCE_RAD)


@nb.njit(cache=True, nogil=True)
def _first_beyond(p: np.ndarray, r: float) -> int:
    """The index of the first point of ``p`` [M, 2] at least ``r`` from ``p[0]`` (the last point when
    none is): the first index of ``np.hypot(p - p[0]) >= r``, without the whole array."""
    for k in range(p.shape[0]):
        if math.hypot(p[k, 0] - p[0, 0], p[k, 1] - p[0, 1]) >= r:
            return k
    return p.shape[0] - 1


@nb.njit(cache=True, nogil=True)
def _last_beyond(p: np.ndarray, r: float) -> int:
    """The index of the last point of ``p`` [M, 2] at least ``r`` from ``p[-1]``, -1 when none is."""
    m = p.shape[0] - 1
    for k in range(m, -1, -1):
        if math.hypot(p[k, 0] - p[m, 0], p[k, 1] - p[m, 1]) >= r:
            return k
    return -1


def heading_change(ctx: DecisionContext, c: Candidate) -> float:
    """|turn| from the robot's heading to the direction of the first metre of the path [rad]."""
    p = c.path
    if len(p) < 2:
        d = c.centroid - np.array([ctx.pose.x, ctx.pose.y])
    else:
        far = _first_beyond(p, 1.0)  # the first point at least 1 m from the start
        d = p[far] - p[0]
    if not np.any(d):
        return 0.0
    return abs(wrap_angle(math.atan2(float(d[1]), float(d[0])) - ctx.pose.yaw))
