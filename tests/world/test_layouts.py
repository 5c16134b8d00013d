import itertools
import math

import numpy as np
import pytest
from scipy import ndimage

from explorl.world.layout import rasterise
from explorl.world.layouts import BUILTIN_LAYOUTS
from explorl.world.map_io import load_map
from explorl.world.world import world_from_layout

EXPECTED_FREE_M2 = {"aws_house": 158.0, "aws_bookstore": 155.0}


@pytest.mark.parametrize("name", list(BUILTIN_LAYOUTS))
def test_builtin_world_basics(name):
    world = world_from_layout(BUILTIN_LAYOUTS[name]())
    assert world.spawn.x == 0.0 and world.spawn.y == 0.0 and world.spawn.yaw == 0.0
    assert world.clearance_at(0.0, 0.0) > 0.3
    assert world.free_area_m2() == pytest.approx(EXPECTED_FREE_M2[name], rel=0.05)
    # the robot's footprint, swept over its configuration space, covers nearly all free space
    cspace = world.reachable_free(0.15)
    disc = np.hypot(*np.mgrid[-4:5, -4:5]) <= 0.15 / world.truth.resolution + 1
    swept = ndimage.binary_dilation(cspace, structure=disc) & world.truth.free
    assert swept.sum() / world.truth.free.sum() > 0.97


@pytest.mark.parametrize("name", list(BUILTIN_LAYOUTS))
def test_scripted_route_is_collision_free(name):
    world = world_from_layout(BUILTIN_LAYOUTS[name]())
    route = world.layout.route
    assert route[0] == (0.0, 0.0) and route[-1] == (0.0, 0.0)
    for (x0, y0), (x1, y1) in itertools.pairwise(route):
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) / 0.02))
        for t in np.linspace(0, 1, n):
            assert world.clearance_at(x0 + t * (x1 - x0), y0 + t * (y1 - y0)) >= 0.15


@pytest.mark.shared
@pytest.mark.parametrize("name", list(BUILTIN_LAYOUTS))
def test_layout_matches_reference_map(reference_maps, name):
    ours = rasterise(BUILTIN_LAYOUTS[name](), 0.05)
    ref, _ = load_map(reference_maps / name / "map.yaml")
    x, y = ref.cell_centres()
    ix, iy = ours.world_to_cell(x, y)
    inside = ours.in_bounds(ix, iy)
    our_free = np.zeros(ref.data.shape, dtype=bool)
    our_free[inside] = ours.data[iy[inside], ix[inside]] == 0
    ref_free = ref.data == 0
    iou = (our_free & ref_free).sum() / (our_free | ref_free).sum()
    assert iou >= 0.85, f"{name}: free-space IoU {iou:.3f}"
    # same extent of the known area, within a few cells
    ys, xs = np.nonzero(ref_free)
    ys2, xs2 = np.nonzero(our_free)
    assert abs(xs.min() - xs2.min()) <= 6 and abs(xs.max() - xs2.max()) <= 6
    assert abs(ys.min() - ys2.min()) <= 6 and abs(ys.max() - ys2.max()) <= 6


@pytest.mark.parametrize("origin", [(0.0, 0.0), (-7.35, -2.05), (-0.0, -0.0), (3.1, -11.95)])
def test_the_axis_aligned_centres_are_the_grids_cell_centres_bit_for_bit(origin):
    """rasterise's broadcast row and column (`_axis_centres`) against `GridMap.cell_centres`, the sign of
    zero included, in two row blocks; a turned grid falls back to the full arrays."""
    from explorl.world.gridmap import GridMap
    from explorl.world.layout import _axis_centres

    grid = GridMap.filled(173, 91, 0.05, (*origin, 0.0))
    for r0, r1 in [(0, 40), (40, 91)]:
        x, y = _axis_centres(grid, r0, r1)
        wx, wy = grid.cell_centres((r0, r1))
        assert x.shape == wx.shape == (r1 - r0, 173)
        assert np.array_equal(x, wx) and np.array_equal(y, wy)
        assert np.array_equal(np.signbit(x), np.signbit(wx)) and np.array_equal(np.signbit(y), np.signbit(wy))
    turned = GridMap.filled(30, 20, 0.05, (*origin, 0.3))
    x, y = _axis_centres(turned, 0, 20)
    wx, wy = turned.cell_centres((0, 20))
    assert np.array_equal(x, wx) and np.array_equal(y, wy) and x.strides[0] != 0
