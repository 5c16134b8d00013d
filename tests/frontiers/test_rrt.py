"""RRT frontier detectors on hand-made maps."""

from __future__ import annotations

import numpy as np
import pytest

from explorl.core.types import CellState
from explorl.frontiers.rrt import RrtDetector, _segment_state
from explorl.world.gridmap import GridMap


def _map() -> GridMap:
    """A known free 4 m x 4 m room (walls closed except a 1 m gap on the east side) in unknown space."""
    d = np.full((80, 80), CellState.UNKNOWN, dtype=np.int8)
    d[20:60, 20:60] = CellState.FREE
    d[20:60, 20] = d[20:60, 59] = CellState.OCCUPIED
    d[20, 20:60] = d[59, 20:60] = CellState.OCCUPIED
    d[35:45, 59] = CellState.FREE  # the gap, at y = 3.5..4.5, x = 5.9
    return GridMap(d, 0.1, (0.0, 0.0, 0.0))


def test_segment_states() -> None:
    g = _map()
    args = (g.data, 10.0, 0.0, 0.0)
    assert _segment_state(*args, 3.0, 3.0, 4.0, 4.0) == 1  # inside the room
    assert _segment_state(*args, 3.0, 3.0, 3.0, 6.5) == 0  # through the north wall
    assert _segment_state(*args, 5.0, 4.0, 6.5, 4.0) == -1  # out of the gap into unknown space
    assert _segment_state(*args, 3.0, 3.0, 9.0, 3.0) == 0  # off the map edge counts as blocked (wall first)


@pytest.mark.parametrize("kind", ["global", "local"])
def test_detectors_find_the_gap_and_only_the_gap(kind: str) -> None:
    g = _map()
    det = RrtDetector(kind, (4.0, 4.0), np.random.default_rng(0), iterations=50)
    found = np.vstack([det.step(g, (4.0, 4.0)) for _ in range(60)])
    assert len(found) > 0
    # every frontier point lies just past the gap (the walls are closed elsewhere)
    assert np.all(found[:, 0] > 5.9) and np.all((found[:, 1] > 3.0) & (found[:, 1] < 5.0))
    assert det.n_tree > 1
    if kind == "local":
        assert det.n_tree < 200  # reset to the robot after every detection


def test_seeded_detectors_repeat() -> None:
    g = _map()
    a = RrtDetector("global", (4.0, 4.0), np.random.default_rng(3), iterations=30)
    b = RrtDetector("global", (4.0, 4.0), np.random.default_rng(3), iterations=30)
    for _ in range(10):
        np.testing.assert_array_equal(a.step(g, (4.0, 4.0)), b.step(g, (4.0, 4.0)))


def test_bad_kind() -> None:
    with pytest.raises(ValueError, match="global or local"):
        RrtDetector("medium", (0.0, 0.0), np.random.default_rng(0))
