"""The persistent obstacle layer (costmap_2d's marking and clearing) on hand-made scans, and in the plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorl.core.types import CellState
from explorl.navigation.costmap import LETHAL, build_costmap
from explorl.navigation.obstacle_layer import ObstacleLayer
from explorl.world.gridmap import GridMap


def _fan(x: float, y: float, ranges: np.ndarray, angles: np.ndarray, max_range: float):
    ends = np.column_stack([x + ranges * np.cos(angles), y + ranges * np.sin(angles)])
    return ends, ranges < max_range


def _cells(layer: ObstacleLayer) -> set[tuple[int, int]]:
    ix, iy = layer.geometry.world_to_cell(*layer.points().T)
    return set(zip(ix.tolist(), iy.tolist(), strict=True))


def test_a_return_is_marked_and_stays_when_the_lidar_looks_elsewhere() -> None:
    layer = ObstacleLayer(0.1, (0.0, 0.0, 0.0), 100, 100)
    ends, hit = _fan(2.05, 5.05, np.array([2.0]), np.array([0.0]), 3.5)  # a wall cell at x = 4.05
    layer.update(2.05, 5.05, ends, hit)
    assert _cells(layer) == {(40, 50)}
    v = layer.version
    # the next scan looks the other way, out of range: the wall stays
    ends, hit = _fan(2.05, 5.05, np.array([3.5]), np.array([math.pi]), 3.5)
    layer.update(2.05, 5.05, ends, hit)
    assert _cells(layer) == {(40, 50)} and layer.version == v
    # the costmap built on the layer's points has the wall where only that first scan saw it
    grid = GridMap(np.full((100, 100), CellState.FREE, dtype=np.int8), 0.1)
    assert build_costmap(grid, layer.points()).value_at(4.05, 5.05) == LETHAL


def test_a_beam_through_a_mark_clears_it_and_returns_win_within_one_scan() -> None:
    layer = ObstacleLayer(0.1, (0.0, 0.0, 0.0), 100, 100)
    ends, hit = _fan(2.05, 5.05, np.array([2.0]), np.array([0.0]), 3.5)
    layer.update(2.05, 5.05, ends, hit)
    # the obstacle moved: a beam now ends 1 m beyond the old mark, passing through its cell
    ends, hit = _fan(2.05, 5.05, np.array([3.0]), np.array([0.0]), 3.5)
    layer.update(2.05, 5.05, ends, hit)
    assert _cells(layer) == {(50, 50)}
    # a beam without a return clears its whole length, its last cell included
    ends, hit = _fan(2.05, 5.05, np.array([3.0]), np.array([0.0]), 3.0)
    layer.update(2.05, 5.05, ends, hit)
    assert _cells(layer) == set()
    # two beams of one scan: one ends in a cell the other passes through; the return is kept
    ends = np.array([[4.05, 5.05], [6.05, 5.05]])
    layer.update(2.05, 5.05, ends, np.array([True, True]))
    assert _cells(layer) == {(40, 50), (60, 50)}


def test_clearing_near_the_robot_keeps_what_lies_beyond() -> None:
    layer = ObstacleLayer(0.1, (0.0, 0.0, 0.0), 100, 100)
    ends = np.array([[3.05, 5.05], [8.05, 5.05]])
    layer.update(2.05, 5.05, ends, np.array([True, True]))
    assert len(layer.points_beyond(2.05, 5.05, 3.5)) == 1
    layer.clear_within(2.05, 5.05, 3.5)
    assert _cells(layer) == {(80, 50)}
    layer.clear()
    assert len(layer) == 0


def test_the_layer_follows_a_map_that_grows_and_a_rotated_frame() -> None:
    layer = ObstacleLayer(0.1, (0.0, 0.0, 0.0), 50, 50)
    layer.update(1.05, 1.05, np.array([[3.05, 1.05]]), np.array([True]))
    grown = GridMap(np.full((80, 90), CellState.UNKNOWN, dtype=np.int8), 0.1, (-2.0, -1.0, 0.0))
    moved = layer.follow(grown)
    assert moved is not layer
    np.testing.assert_allclose(moved.points(), [[3.05, 1.05]])
    same = GridMap(np.zeros((50, 50), dtype=np.int8), 0.1, (0.0, 0.0, 0.0))
    assert layer.follow(same) is layer
    # a rotated map: the mark is where the beam ended in the world frame
    rot = ObstacleLayer(0.1, (1.0, 1.0, math.pi / 2), 60, 60)
    rot.update(0.55, 1.55, np.array([[0.55, 3.55]]), np.array([True]))
    np.testing.assert_allclose(rot.points(), [[0.55, 3.55]], atol=1e-9)


def test_marks_on_cells_a_map_holds_free_are_left_out_on_request() -> None:
    layer = ObstacleLayer(0.1, (0.0, 0.0, 0.0), 100, 100)
    layer.update(2.05, 5.05, np.array([[4.05, 5.05], [6.05, 5.05], [2.05, 8.05]]), np.array([True] * 3))
    grid = GridMap(np.full((100, 100), CellState.UNKNOWN, dtype=np.int8), 0.1)
    grid.data[50, 40] = CellState.FREE  # the corrected map says the first mark's cell is free
    grid.data[50, 60] = CellState.OCCUPIED
    assert _cells(layer) == {(40, 50), (60, 50), (20, 80)}
    kept = layer.points(unless_free=grid)
    ix, iy = grid.world_to_cell(*kept.T)
    assert set(zip(ix.tolist(), iy.tolist(), strict=True)) == {(60, 50), (20, 80)}
    assert len(layer.points_beyond(2.05, 5.05, 2.5, unless_free=grid)) == 2
    with pytest.raises(ValueError, match="cells"):
        layer.points(unless_free=GridMap(np.zeros((10, 10), dtype=np.int8), 0.1))
    with pytest.raises(ValueError, match="m cells"):
        layer.points(unless_free=GridMap(grid.data, 0.1, (1.0, 0.0, 0.0)))


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (-3.7, 2.15, 0.4), (1.0, -1.0, -2.9)])
def test_the_compiled_update_traces_the_cells_the_grid_conversion_gives(origin) -> None:
    """``update`` converts the beam ends to grid units inside its compiled call: the same cells
    cleared and marked as :meth:`GridMap.world_to_grid` then the trace give, bit for bit, on random
    scans from random poses in a turned and shifted frame."""
    from explorl.navigation.obstacle_layer import _trace

    rng = np.random.default_rng(7)
    fast = ObstacleLayer(0.1, origin, 120, 90)
    ref = ObstacleLayer(0.1, origin, 120, 90)
    g = ref.geometry
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    for _ in range(40):
        gx, gy = rng.uniform(5, 115), rng.uniform(5, 85)
        x, y = g.grid_to_world(gx, gy)
        x, y = float(x), float(y)
        ranges = rng.uniform(0.05, 3.5, len(angles))
        ranges[rng.random(len(angles)) < 0.3] = 3.5
        ends, hit = _fan(x, y, ranges, angles + rng.uniform(-math.pi, math.pi), 3.5)
        fast.update(x, y, ends, hit)
        sx, sy = g.grid_point(x, y)
        ex, ey = g.world_to_grid(ends[:, 0], ends[:, 1])
        n = _trace(ref.cells, sx, sy, np.ascontiguousarray(ex), np.ascontiguousarray(ey), hit, ref._box)
        if n:
            ref._changed()
        assert np.array_equal(fast.cells, ref.cells) and np.array_equal(fast._box, ref._box)
    assert 0 < np.count_nonzero(fast.cells) < fast.cells.size


def test_scan_endpoints_are_numpys_arithmetic_bit_for_bit() -> None:
    """``Scan.endpoints`` in one compiled loop: the same bits as numpy's ``x + r cos(yaw + a)``."""
    from explorl.core.types import Pose2
    from explorl.sensors.scans import Scan

    rng = np.random.default_rng(3)
    for _ in range(50):
        angles = np.sort(rng.uniform(-math.pi, math.pi, 360))
        ranges = rng.uniform(0.0, 3.5, 360)
        pose = Pose2(*rng.uniform(-50, 50, 2), rng.uniform(-4 * math.pi, 4 * math.pi))
        scan = Scan(Pose2(0.0, 0.0, 0.0), angles, ranges, ranges < 3.5, 3.5)
        a = pose.yaw + angles
        ref = np.column_stack([pose.x + ranges * np.cos(a), pose.y + ranges * np.sin(a)])
        assert np.array_equal(scan.endpoints(pose), ref)
        a = scan.pose.yaw + angles
        own = np.column_stack([ranges * np.cos(a), ranges * np.sin(a)])
        assert np.array_equal(scan.endpoints(), own)
    # a scan of other dtypes (a ROS message's float32 ranges) is converted, not refused
    r32 = Scan(Pose2(1.0, 2.0, 0.5), angles.astype(np.float32), ranges.astype(np.float32), ranges < 3.5, 3.5)
    a = 0.5 + angles.astype(np.float32).astype(np.float64)
    r = ranges.astype(np.float32).astype(np.float64)
    assert np.array_equal(r32.endpoints(), np.column_stack([1.0 + r * np.cos(a), 2.0 + r * np.sin(a)]))


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (-3.7, 2.15, 0.4)])
def test_the_compiled_marks_unless_free_are_numpys_centres_bit_for_bit(origin) -> None:
    """``points(unless_free=...)`` (one compiled pass) against the numpy it replaced: the marked cells
    the map does not hold free, in ``np.nonzero``'s order, each centre as ``cell_to_world`` gives it."""
    rng = np.random.default_rng(3)
    layer = ObstacleLayer(0.1, origin, 120, 90)
    layer.cells[:] = rng.random(layer.cells.shape) < 0.05
    layer._box[:] = (7, 4, 113, 88)
    layer._changed()
    data = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(90, 120))
    grid = GridMap(data, 0.1, origin)
    x0, y0, x1, y1 = (int(v) for v in layer._box)
    marked = layer.cells[y0:y1, x0:x1].astype(bool) & ~(data[y0:y1, x0:x1] == CellState.FREE)
    iy, ix = np.nonzero(marked)
    want = np.column_stack(layer.geometry.cell_to_world(ix + x0, iy + y0))
    got = layer.points(unless_free=grid)
    assert got.shape == want.shape and 100 < len(got) < marked.size
    assert np.array_equal(got, want)
    empty = ObstacleLayer(0.1, origin, 120, 90)
    assert empty.points(unless_free=grid).shape == (0, 2)
