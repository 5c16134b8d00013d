"""RRT frontier detectors (rrt_exploration's global and local detectors), numba.

Each iteration samples a point uniformly in the map bounds, steers from the nearest tree vertex by at
most ``eta`` and walks the segment on the occupancy grid: reaching unknown space makes the new point a
frontier point (the tree is not extended; the local detector then resets its tree to the robot),
hitting an obstacle discards it, free space adds it to the tree. The global tree (eta 1.0 m) lives for
the whole episode; the local one (eta 0.75 m) restarts at the robot after every detection.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from explorl.world.gridmap import GridMap


@nb.njit(cache=True, nogil=True)
def _segment_state(
    data: np.ndarray, inv_res: float, ox: float, oy: float, x0: float, y0: float, x1: float, y1: float
) -> int:
    """-1 if the segment reaches an unknown cell, 0 if it hits an occupied one or leaves the map, else 1."""
    h, w = data.shape
    d = math.hypot(x1 - x0, y1 - y0)
    n = max(1, math.ceil(d * inv_res * 2.0))
    for k in range(1, n + 1):
        f = k / n
        ix = math.floor(((x0 + f * (x1 - x0)) - ox) * inv_res)
        iy = math.floor(((y0 + f * (y1 - y0)) - oy) * inv_res)
        if ix < 0 or iy < 0 or ix >= w or iy >= h:
            return 0
        v = data[iy, ix]
        if v == -1:
            return -1
        if v > 50:
            return 0
    return 1


@nb.njit(cache=True, nogil=True)
def _iterate(
    data: np.ndarray,
    inv_res: float,
    ox: float,
    oy: float,
    samples: np.ndarray,
    tree: np.ndarray,
    n_tree: int,
    eta: float,
    local: bool,
    robot_x: float,
    robot_y: float,
    out: np.ndarray,
) -> tuple[int, int]:
    n_out = 0
    for s in range(samples.shape[0]):
        sx = samples[s, 0]
        sy = samples[s, 1]
        best = 0
        best_d = 1e300
        for i in range(n_tree):
            dd = (tree[i, 0] - sx) ** 2 + (tree[i, 1] - sy) ** 2
            if dd < best_d:
                best_d = dd
                best = i
        nx, ny = tree[best, 0], tree[best, 1]
        dist = math.sqrt(best_d)
        if dist > eta:
            nx = nx + (sx - nx) * eta / dist
            ny = ny + (sy - ny) * eta / dist
        else:
            nx, ny = sx, sy
        state = _segment_state(data, inv_res, ox, oy, tree[best, 0], tree[best, 1], nx, ny)
        if state == -1:
            out[n_out, 0] = nx
            out[n_out, 1] = ny
            n_out += 1
            if local:
                tree[0, 0] = robot_x
                tree[0, 1] = robot_y
                n_tree = 1
        elif state == 1 and n_tree < tree.shape[0]:
            tree[n_tree, 0] = nx
            tree[n_tree, 1] = ny
            n_tree += 1
    return n_tree, n_out


class RrtDetector:
    """One RRT detector; call :meth:`step` with the current map and robot position."""

    def __init__(
        self,
        kind: str,
        start_xy: tuple[float, float],
        rng: np.random.Generator,
        eta_m: float | None = None,
        iterations: int = 10,
        capacity: int = 4000,
    ):
        if kind not in ("global", "local"):
            raise ValueError(f"RRT detector kind must be global or local, got {kind!r}")
        self.kind = kind
        self.eta = eta_m if eta_m is not None else (1.0 if kind == "global" else 0.75)
        self.iterations = iterations
        self.rng = rng
        self.tree = np.zeros((capacity, 2))
        self.tree[0] = start_xy
        self.n_tree = 1
        self._out = np.zeros((iterations, 2))

    def step(self, grid: GridMap, robot_xy: tuple[float, float]) -> np.ndarray:
        """Run ``iterations`` RRT iterations; returns the frontier points found [N, 2]."""
        x0, y0, x1, y1 = grid.bounds()
        samples = self.rng.uniform((x0, y0), (x1, y1), size=(self.iterations, 2))
        self.n_tree, n = _iterate(
            grid.data,
            1.0 / grid.resolution,
            grid.origin[0],
            grid.origin[1],
            samples,
            self.tree,
            self.n_tree,
            self.eta,
            self.kind == "local",
            float(robot_xy[0]),
            float(robot_xy[1]),
            self._out,
        )
        return self._out[:n].copy()
