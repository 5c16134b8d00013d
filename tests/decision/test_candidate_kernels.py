"""The decision's compiled helpers against the numpy they replaced, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from explorl.decision.candidates import _free_member, _free_members
from explorl.frontiers.detect import Cluster
from explorl.navigation.costmap import Costmap
from explorl.world.gridmap import GridMap


def _free_members_numpy(cluster: Cluster, costmap: Costmap, max_cost: int) -> np.ndarray:
    m = cluster.members
    g = costmap.grid
    ix, iy = g.world_to_cell(m[:, 0], m[:, 1])
    ok = g.in_bounds(ix, iy)
    ok[ok] = costmap.cost[iy[ok], ix[ok]] < max_cost
    return m[ok]


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (-2.35, 1.1, 0.7)])
@pytest.mark.parametrize("window", [False, True])
def test_the_members_below_a_cost_are_numpys_bit_for_bit(origin, window) -> None:
    """Members inside, on the edge of and outside the grid, on a turned grid and on a window of one
    (an offset), against ``world_to_cell`` + ``in_bounds`` + the cost lookup; the nearest of them too."""
    rng = np.random.default_rng(11)
    grid = GridMap(np.zeros((70, 90), dtype=np.int8), 0.1, origin)
    if window:
        grid = grid.window(13, 9, 80, 61)
    cost = rng.integers(0, 255, size=(grid.height, grid.width)).astype(np.uint8)
    costmap = Costmap(grid, cost, np.zeros(cost.shape, bool), np.zeros(cost.shape))
    n_kept = 0
    for _ in range(30):
        gx, gy = rng.uniform(-5, grid.width + 5, 40), rng.uniform(-5, grid.height + 5, 40)
        gx[:3], gy[:3] = 0.0, np.arange(3.0)  # on the grid's edge
        wx, wy = grid.grid_to_world(gx, gy)
        cluster = Cluster(np.array([wx.mean(), wy.mean()]), 40, np.column_stack([wx, wy]))
        want = _free_members_numpy(cluster, costmap, 128)
        got = _free_members(cluster, costmap, 128)
        assert got.shape == want.shape and np.array_equal(got, want)
        n_kept += len(got)
        if len(want):
            j = int(np.argmin(((want - cluster.centre) ** 2).sum(1)))
            assert _free_member(cluster, costmap, 128) == (float(want[j, 0]), float(want[j, 1]))
        else:
            assert _free_member(cluster, costmap, 128) is None
    assert 100 < n_kept < 30 * 40
