"""The compiled grid-to-grid mappings (`explorl.world.frame_kernels`) against the numpy arithmetic they
replace, bit for bit: the truth resampled onto a map's cells (`truth_on_grid`) and the coverage meter's
two reference passes, on worlds and frames that exercise a rotated pose, a rotated grid and a window."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorl.core.types import CellState, Pose2, compose_poses
from explorl.sim.coverage import CoverageMeter
from explorl.slam.metrics import truth_on_grid
from explorl.world.frame_kernels import count_centres, geometry, keep_centres_in, pose_rotation
from explorl.world.gridmap import GridMap
from explorl.world.registry import load_world


def _truth_on_grid_numpy(truth: GridMap, grid: GridMap, start: Pose2) -> np.ndarray:
    """The numpy resampling `truth_on_grid` was until 2026-12-24 (the reference)."""
    k = max(1, int(np.ceil(grid.resolution / truth.resolution - 1e-9)))
    offs = (np.arange(k) + 0.5) / k
    iy, ix = np.mgrid[0 : grid.height, 0 : grid.width]
    c, s = np.cos(start.yaw), np.sin(start.yaw)
    solid_any = np.zeros(iy.shape, dtype=bool)
    for oy in offs:
        for ox in offs:
            mx, my = grid.grid_to_world(ix + ox, iy + oy)
            cx, cy = truth.world_to_cell(start.x + c * mx - s * my, start.y + s * mx + c * my)
            ok = truth.in_bounds(cx, cy)
            vals = np.full(iy.shape, CellState.OCCUPIED, dtype=np.int8)
            vals[ok] = truth.data[cy[ok], cx[ok]]
            solid_any |= vals != CellState.FREE
    return np.where(solid_any, CellState.OCCUPIED, CellState.FREE).astype(np.int8)


def _frames() -> list[tuple[str, Pose2, GridMap]]:
    """(world, frame, map grid): the spawn on an axis-aligned grid, a turned frame, a turned grid origin
    and a window (an offset) of a grid."""
    out = []
    for name in ("aws_house", "maze:4"):
        world = load_world(name)
        x0, y0, x1, y1 = world.truth.bounds()
        size = max(x1 - x0, y1 - y0) + 4.0
        axis = GridMap.filled(int(size / 0.1), int(size / 0.1), 0.1, (-size / 2, -size / 2, 0.0))
        out.append((name, world.spawn, axis))
        turned = Pose2(world.spawn.x + 0.37, world.spawn.y - 0.21, world.spawn.yaw + 0.61)
        out.append((name, turned, axis))
        rot = GridMap.filled(int(size / 0.1), int(size / 0.1), 0.1, (-size / 2 + 0.03, -size / 2, 0.2))
        out.append((name, turned, rot))
        out.append((name, world.spawn, axis.window(13, 7, axis.width - 21, axis.height - 5)))
    return out


@pytest.mark.parametrize("case", range(8))
def test_truth_on_grid_is_the_numpy_resampling_bit_for_bit(case: int) -> None:
    name, frame, grid = _frames()[case]
    world = load_world(name)
    got = truth_on_grid(world.truth, grid, frame)
    want = _truth_on_grid_numpy(world.truth, grid, frame)
    assert got.dtype == np.int8 and got.shape == want.shape
    np.testing.assert_array_equal(got, want)
    assert (got == CellState.FREE).sum() > 1000, "the frame must put the world's free space on the grid"


@pytest.mark.parametrize("case", [0, 1, 2, 4, 6])
def test_the_coverage_references_are_the_numpy_passes_bit_for_bit(case: int) -> None:
    """`count_centres` and `keep_centres_in` against the meter's numpy passes they replace."""
    name, frame, grid = _frames()[case]
    world = load_world(name)
    reach = world.reachable_free(0.0)
    packed = np.packbits(reach, axis=1)
    tw = reach.shape[1]
    # the weights: each reachable truth cell's centre carried into the map frame
    ry, rx = np.nonzero(reach)
    wx, wy = world.truth.cell_to_world(rx, ry)
    mxy = compose_poses(frame.inverse().as_array(), np.column_stack([wx, wy, np.zeros_like(wx)]))
    cix, ciy = grid.world_to_cell(mxy[:, 0], mxy[:, 1])
    cin = grid.in_bounds(cix, ciy)
    want = np.zeros((grid.height, grid.width), dtype=np.int64)
    np.add.at(want, (ciy[cin], cix[cin]), 1)
    got = np.zeros((grid.height, grid.width), dtype=np.uint8)
    inv = pose_rotation(*frame.inverse().as_array())
    count_centres(packed, tw, geometry(world.truth), inv, geometry(grid), got)
    np.testing.assert_array_equal(got, want)
    assert want.sum() > 1000
    # the free reference: map cells whose centre lands on a set cell of the mask (half of the reachable
    # truth here, so that both branches are taken)
    reach[:, : tw // 2] = False
    packed = np.packbits(reach, axis=1)
    ref = truth_on_grid(world.truth, grid, frame) == CellState.FREE
    gy, gx = np.nonzero(ref)
    mx, my = grid.cell_to_world(gx, gy)
    wxy = compose_poses(frame.as_array(), np.column_stack([mx, my, np.zeros_like(mx)]))
    tx, ty = world.truth.world_to_cell(wxy[:, 0], wxy[:, 1])
    tin = world.truth.in_bounds(tx, ty)
    keep = np.zeros(len(gx), bool)
    keep[tin] = reach[ty[tin], tx[tin]]
    want_ref = ref.copy()
    want_ref[gy[~keep], gx[~keep]] = False
    keep_centres_in(ref, geometry(grid), pose_rotation(*frame.as_array()), packed, tw, geometry(world.truth))
    np.testing.assert_array_equal(ref, want_ref)
    assert 0 < want_ref.sum() < len(gx)


def test_a_meter_counts_a_fully_known_map_as_covered() -> None:
    """End to end through the kernels: the truth resampled onto the map, handed back as the estimate,
    covers every reference cell."""
    world = load_world("maze:4")
    x0, y0, x1, y1 = world.truth.bounds()
    size = math.hypot(x1 - x0, y1 - y0) + 2.0  # the whole world, however the map frame turns
    c = world.spawn.inverse().compose(Pose2((x0 + x1) / 2, (y0 + y1) / 2, 0.0))
    grid = GridMap.filled(int(size / 0.1), int(size / 0.1), 0.1, (c.x - size / 2, c.y - size / 2, 0.0))
    meter = CoverageMeter(world, grid, 0.2)
    truth = GridMap(truth_on_grid(world.truth, grid, world.spawn), grid.resolution, grid.origin)
    assert meter.n_reference > 5000
    assert meter.measure(truth) == (1.0, 1.0)  # every reachable truth centre falls on a known cell
    assert meter.measure(grid)[0] == 0.0
    assert math.isclose(meter.reachable_area_m2, np.count_nonzero(world.reachable_free(0.0)) * 0.05**2)
