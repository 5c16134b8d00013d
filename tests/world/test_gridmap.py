import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from explorl.core.errors import ExplorlError
from explorl.core.types import CellState
from explorl.world.gridmap import GridMap


@pytest.mark.parametrize("yaw", [0.0, 0.3, -1.2, math.pi / 2])
def test_cell_world_round_trip(yaw):
    g = GridMap.filled(40, 30, 0.05, (1.5, -2.0, yaw), value=0)
    iy, ix = np.mgrid[0:30, 0:40]
    x, y = g.cell_to_world(ix, iy)
    jx, jy = g.world_to_cell(x, y)
    np.testing.assert_array_equal(jx, ix)
    np.testing.assert_array_equal(jy, iy)


@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(-math.pi, math.pi))
def test_world_grid_round_trip(x, y, yaw):
    g = GridMap.filled(10, 10, 0.1, (0.2, 0.3, yaw))
    gx, gy = g.world_to_grid(x, y)
    wx, wy = g.grid_to_world(gx, gy)
    assert float(wx) == pytest.approx(x, abs=1e-9)
    assert float(wy) == pytest.approx(y, abs=1e-9)


def test_cell_zero_is_at_origin_and_rows_go_up():
    g = GridMap.filled(10, 5, 0.5, (-1.0, 2.0, 0.0), value=0)
    x, y = g.cell_to_world(0, 0)
    assert (float(x), float(y)) == (-0.75, 2.25)
    ix, iy = g.world_to_cell(-1.0 + 0.5 * 3.2, 2.0 + 0.5 * 4.9)
    assert (int(ix), int(iy)) == (3, 4)
    assert g.value_at(100.0, 100.0) == -1  # outside reads unknown


def test_masks_and_area():
    g = GridMap(np.array([[0, 100], [-1, 0]], dtype=np.int8), 0.1)
    assert g.free.sum() == 2 and g.occupied.sum() == 1 and g.unknown.sum() == 1
    assert g.free_area_m2() == pytest.approx(0.02)
    np.testing.assert_array_equal(g.solid_mask(), [[0, 1], [1, 0]])


@pytest.mark.parametrize(
    ("data", "res"), [(np.zeros((0, 3)), 0.1), (np.zeros((3, 3)), 0.0), (np.zeros((3, 3)), -1)]
)
def test_bad_grid_rejected(data, res):
    with pytest.raises(ExplorlError):
        GridMap(data, res)


def test_known_area_counts_the_known_box_as_the_whole_map():
    data = np.full((40, 50), CellState.UNKNOWN, dtype=np.int8)
    data[10:20, 5:30] = CellState.FREE
    data[12, 7] = CellState.OCCUPIED
    whole = GridMap(data, 0.1, (0.0, 0.0, 0.0))
    boxed = GridMap(data, 0.1, (0.0, 0.0, 0.0), known_box=(5, 10, 30, 20))
    assert whole.known_area_m2() == boxed.known_area_m2() == 250 * 0.1**2
    empty = GridMap(
        np.full((4, 4), CellState.UNKNOWN, dtype=np.int8), 0.1, (0.0, 0.0, 0.0), known_box=(4, 4, 0, 0)
    )
    assert empty.known_area_m2() == 0.0
