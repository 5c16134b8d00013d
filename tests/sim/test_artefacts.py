"""The time toward artefacts: goals whose unknown cells are hardly any of coverage_free's reference cells
(frontiers in front of wall faces the lidar never hit), an evaluation-only figure of every episode."""

from __future__ import annotations

import numpy as np
import pytest

from explorl.core.types import CellState
from explorl.sim.coverage import CoverageMeter
from explorl.sim.episode import EpisodeConfig, run_episode
from explorl.sim.episode_summary import ARTEFACT_SHARE, toward_artefacts
from explorl.world.gridmap import GridMap

from ..worlds import two_rooms


def _brute_share(meter: CoverageMeter, grid: GridMap, x: float, y: float, radius_m: float) -> float | None:
    ref = meter._free_ref
    holds = set(zip(ref.iy.tolist(), ref.ix.tolist(), strict=True))
    cx, cy = (int(v) for v in grid.world_to_cell(x, y))
    rc = round(radius_m / grid.resolution)
    unknown = real = 0
    for r in range(cy - rc, cy + rc + 1):
        for c in range(cx - rc, cx + rc + 1):
            inside = 0 <= r < grid.height and 0 <= c < grid.width
            if not inside or (r - cy) ** 2 + (c - cx) ** 2 > rc * rc or grid.data[r, c] != CellState.UNKNOWN:
                continue
            unknown += 1
            real += (r, c) in holds
    return real / unknown if unknown else None


def test_the_share_behind_a_goal_is_the_unknown_cells_holding_reachable_truth() -> None:
    world = two_rooms()
    res = run_episode(EpisodeConfig(world="two_rooms", budget_s=20.0), world=world)
    grid = res.grid
    meter = CoverageMeter(world, grid)
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = grid.bounds()
    checked = 0
    for x, y in zip(rng.uniform(x0 + 0.5, x1 - 0.5, 60), rng.uniform(y0 + 0.5, y1 - 0.5, 60), strict=True):
        want = _brute_share(meter, grid, x, y, 1.0)
        assert meter.reference_share(grid, x, y, 1.0) == want
        checked += want is not None and 0.0 < want < 1.0
    assert checked > 0  # some discs straddle the known and the truth's edges
    unknown = GridMap.filled(grid.width, grid.height, grid.resolution, grid.origin)
    assert meter.reference_share(unknown, 1.0, 0.0, 0.5) == 1.0  # open floor in the first room
    assert 0.0 < meter.reference_share(unknown, 2.8, 1.0, 0.3) < 1.0  # beside the wall: its cells are not
    assert meter.reference_share(unknown, 5.0, 0.0, 0.2) == 0.0  # inside the table
    known = GridMap(np.zeros_like(grid.data), grid.resolution, grid.origin)
    assert meter.reference_share(known, 1.0, 0.0, 1.0) is None  # nothing unknown near it
    with pytest.raises(ValueError, match="reference_share"):
        meter.reference_share(GridMap.filled(10, 10, grid.resolution, grid.origin), 0.0, 0.0, 1.0)
    m = res.metrics
    assert m.artefact_goal_s is not None and 0.0 <= m.artefact_goal_s <= m.exploration_time


def test_the_time_toward_artefacts_runs_from_each_such_decision_to_the_next() -> None:
    low = ARTEFACT_SHARE / 2
    shares = [(0.0, 0.5), (10.0, low), (20.0, None), (30.0, 0.0), (40.0, ARTEFACT_SHARE)]
    assert toward_artefacts(shares, 50.0, 25.0) == (20.0, 10.0)
    assert toward_artefacts(shares, 50.0, 5.0) == (20.0, 20.0)
    assert toward_artefacts(shares, 50.0, None) == (20.0, 0.0)
    assert toward_artefacts([(0.0, 0.0)], 12.0, None) == (12.0, 0.0)  # the last goal runs to the end
    assert toward_artefacts([], 12.0, None) == (0.0, 0.0)
