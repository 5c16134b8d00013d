"""Pictures of grids: small ones pixel for pixel, big ones cropped to what is known, then reduced."""

from __future__ import annotations

import numpy as np

from explorl.core.types import CellState, Pose2
from explorl.viz.render import FREE_RGB, OCCUPIED_RGB, UNKNOWN_RGB, Canvas, render_exploration_frame
from explorl.world.gridmap import GridMap


def _pixel(canvas: Canvas, x: float, y: float) -> tuple[int, ...]:
    u, v = canvas.to_px(x, y)
    return tuple(canvas.image.getpixel((int(u), int(v))))


def test_a_small_grid_is_drawn_cell_by_cell_at_its_scale() -> None:
    data = np.full((30, 40), CellState.UNKNOWN, dtype=np.int8)
    data[5:20, 3:30] = CellState.FREE
    data[12, 10] = CellState.OCCUPIED
    grid = GridMap(data, 0.1, (-1.0, -2.0, 0.0))
    canvas = Canvas(grid, 3)
    assert canvas.image.size == (120, 90)
    img = np.asarray(canvas.image)
    expect = np.where((np.flipud(data) == 0)[..., None], FREE_RGB, UNKNOWN_RGB)
    expect[np.flipud(data) == 100] = OCCUPIED_RGB
    assert np.array_equal(img, expect.repeat(3, axis=0).repeat(3, axis=1))
    x, y = grid.cell_to_world(10, 12)
    assert _pixel(canvas, float(x), float(y)) == OCCUPIED_RGB


def test_a_big_grid_is_cropped_to_its_known_part_then_reduced() -> None:
    data = np.full((2000, 3000), CellState.UNKNOWN, dtype=np.int8)
    data[1200:1300, 2100:2250] = CellState.FREE
    data[1250, 2100:2250] = CellState.OCCUPIED  # a wall across the known patch
    grid = GridMap(data, 0.1, (0.0, 0.0, 0.0), known_box=(2100, 1200, 2250, 1300))
    cropped = Canvas(grid, 3, max_pixels=200_000)
    w, h = cropped.image.size
    assert w * h <= 200_000 and cropped.scale == 3 and (w, h) == (3 * 170, 3 * 120)
    x, y = grid.cell_to_world(2150, 1250)
    assert _pixel(cropped, float(x), float(y)) == OCCUPIED_RGB
    x, y = grid.cell_to_world(2150, 1220)
    assert _pixel(cropped, float(x), float(y)) == FREE_RGB
    # known everywhere: no crop helps, blocks of cells per pixel; the wall survives the reduction
    data[data == CellState.UNKNOWN] = CellState.FREE
    reduced = Canvas(GridMap(data, 0.1, (0.0, 0.0, 0.0)), 3, max_pixels=200_000)
    w, h = reduced.image.size
    assert w * h <= 200_000 and reduced.scale < 1
    x, y = grid.cell_to_world(2150, 1250)
    assert _pixel(reduced, float(x), float(y)) == OCCUPIED_RGB
    frame = render_exploration_frame(grid, Pose2(215.0, 122.0, 0.0), trail=np.array([[212.0, 121.0, 0.0]]))
    assert frame.size == Canvas(grid, 3).image.size
