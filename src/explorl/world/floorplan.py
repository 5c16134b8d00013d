"""The ``floorplan`` generator: an open plan with an irregular outline, partial walls and scattered
clutter, as real floor plans are drawn (docs/worlds.md). Registered in
:data:`explorl.world.generators.GENERATORS`, and built on that module's helpers."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy import ndimage

from explorl.core.rng import make_rng
from explorl.world.generators import DEFAULT_SIZES, DOOR_M, GeneratorParams, _finish, _free_one_piece
from explorl.world.layout import Item, Layout, rasterise
from explorl.world.shapes import Circle, Polygon, Rect, Shape, rotate_shape, rotated_rect

PASSAGE_M = 0.7
"""the narrowest way ``floorplan`` leaves between its pieces [m]: the planner's lethal radius is 0.2 m
(robot and footprint padding), so a 0.3 m gap the robot fits through on the true map is closed on an
estimated one; its pieces are checked at a 0.35 m radius (the other generators' ways are 0.9 m doors)"""


def _one_region_at(layout: Layout, radii: tuple[float, ...], resolution: float) -> bool:
    """For a layout whose spawn is not chosen yet: whether the free space is one 4-connected region and
    the configuration space of a disc of each radius one region (crumbs of <= 0.05 m^2 aside). One
    raster and one distance transform (capped above the largest radius) serve every radius."""
    grid = rasterise(layout, resolution)
    if not _free_one_piece(grid):
        return False
    clearance = grid.clearance_m(cap_m=max(radii) + resolution)  # exact below the cap
    for r in radii:
        labels, n = ndimage.label(clearance >= r)
        sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:] * resolution**2
        if int(np.count_nonzero(sizes > 0.05)) != 1:
            return False
    return True


def _notch(rng: np.random.Generator, corner: int, w: float, h: float) -> Shape:
    """A solid bite out of one corner of the w x h outline: a rectangle, or a triangle (a diagonal wall)."""
    nw, nh = rng.uniform(0.12, 0.3) * w, rng.uniform(0.12, 0.3) * h
    cx, cy = (0.0 if corner in (0, 3) else w), (0.0 if corner in (0, 1) else h)
    sx, sy = (1.0 if cx == 0.0 else -1.0), (1.0 if cy == 0.0 else -1.0)
    if rng.random() < 0.6:
        xs, ys = sorted((cx, cx + sx * nw)), sorted((cy, cy + sy * nh))
        return Rect(xs[0], ys[0], xs[1], ys[1])
    return Polygon(((cx, cy), (cx + sx * 1.5 * nw, cy), (cx, cy + sy * 1.5 * nh)))


def _island(rng: np.random.Generator, w: float, h: float) -> Shape:
    """A large block in the middle of the plan (a stairwell, a core, a block of rooms the robot cannot
    enter): a rectangle or a star-shaped polygon."""
    r = rng.uniform(0.12, 0.24) * min(w, h)
    cx, cy = w / 2 + rng.uniform(-0.12, 0.12) * w, h / 2 + rng.uniform(-0.12, 0.12) * h
    if rng.random() < 0.5:
        a, b = r * rng.uniform(0.7, 1.4), r * rng.uniform(0.7, 1.4)
        return Rect(cx - a, cy - b, cx + a, cy + b)
    k = int(rng.integers(5, 9))
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, size=k))
    radii = r * rng.uniform(0.65, 1.15, size=k)
    return Polygon(
        tuple(
            (float(cx + q * np.cos(t)), float(cy + q * np.sin(t))) for q, t in zip(radii, angles, strict=True)
        )
    )


def _partition(rng: np.random.Generator, w: float, h: float) -> list[Shape]:
    """A partial wall into the plan from one side of the outline, mostly square to it, sometimes at an
    angle, sometimes with a door gap: rooms half closed, as open plans have."""
    side = int(rng.integers(4))
    along, across = (w, h) if side in (0, 1) else (h, w)
    length = rng.uniform(0.25, 0.6) * across
    at = rng.uniform(0.15, 0.85) * along
    angle = 0.0 if rng.random() < 0.75 else rng.uniform(-0.7, 0.7)
    thick = rng.uniform(0.1, 0.16)
    pieces: list[tuple[float, float]] = [(0.0, length)]
    if length > 2.5 and rng.random() < 0.4:
        d = rng.uniform(0.8, length - 1.0)
        pieces = [(0.0, d), (d + DOOR_M, length)]
    out: list[Shape] = []
    for a, b in pieces:
        mid = (a + b) / 2
        # the wall's own frame: it starts on the side and runs inward at ``angle`` from the normal
        u, v = at + np.sin(angle) * mid, np.cos(angle) * mid
        x, y, direction = {
            0: (u, v, np.pi / 2 - angle),
            1: (u, h - v, -np.pi / 2 + angle),
            2: (v, u, angle),
            3: (w - v, u, np.pi - angle),
        }[side]
        out.append(rotated_rect(float(x), float(y), b - a, thick, float(direction)))
    return out


def _clutter(rng: np.random.Generator, w: float, h: float) -> list[Shape]:
    """One free-standing piece: a cross or a corner of thin walls (screens, shelving ends), a short
    wall, a table on four legs (the legs only: the lidar sees through), a post, or a box."""
    x, y = rng.uniform(0.8, w - 0.8), rng.uniform(0.8, h - 0.8)
    t = rng.uniform(0.0, np.pi)
    kind = rng.choice(6, p=[0.2, 0.15, 0.15, 0.2, 0.15, 0.15])
    if kind == 0:  # a cross
        a, b = rng.uniform(0.8, 2.0), rng.uniform(0.8, 2.0)
        return [rotated_rect(x, y, a, 0.1, t), rotated_rect(x, y, b, 0.1, t + np.pi / 2)]
    if kind == 1:  # a corner (an L)
        a, b = rng.uniform(0.6, 1.6), rng.uniform(0.6, 1.6)
        c, s = np.cos(t), np.sin(t)
        return [
            rotated_rect(x + c * a / 2, y + s * a / 2, a, 0.1, t),
            rotated_rect(x - s * b / 2, y + c * b / 2, b, 0.1, t + np.pi / 2),
        ]
    if kind == 2:  # a short wall
        return [rotated_rect(x, y, rng.uniform(1.0, 3.0), rng.uniform(0.1, 0.2), t)]
    if kind == 3:  # a table's (or a chair's) four legs
        a, b = rng.uniform(0.5, 1.2), rng.uniform(0.5, 1.0)
        c, s = np.cos(t), np.sin(t)
        leg = rng.uniform(0.06, 0.12)
        return [
            Rect(
                x + c * u - s * v - leg / 2,
                y + s * u + c * v - leg / 2,
                x + c * u - s * v + leg / 2,
                y + s * u + c * v + leg / 2,
            )
            for u in (-a / 2, a / 2)
            for v in (-b / 2, b / 2)
        ]
    if kind == 4:  # a post or a round table
        return [Circle(x, y, rng.uniform(0.1, 0.45))]
    return [rotated_rect(x, y, rng.uniform(0.4, 1.4), rng.uniform(0.4, 1.0), t)]  # a box


def floorplan(seed: int, params: GeneratorParams | None = None) -> Layout:
    """An open plan as real floor plans are drawn, unlike the four room-and-door generators: an
    outline with corners cut out (some diagonally), maybe a large block in the middle, partial walls
    from the outline, and scattered clutter (crosses and corners of thin walls, short walls, table
    legs, posts, boxes); now and then turned by a few degrees. Each structural piece and each piece of
    clutter is kept only if the free space and the robot's configuration space stay connected and
    every way through stays at least ``PASSAGE_M`` wide (the configuration space of a 0.35 m disc is
    connected too)."""
    p = params or GeneratorParams(*DEFAULT_SIZES["floorplan"])
    rng = make_rng(seed, "generator", "floorplan")
    w, h = p.width_m, p.height_m
    outer = Rect(0.0, 0.0, w, h)
    walls: list[Shape] = [_notch(rng, c, w, h) for c in range(4) if rng.random() < 0.45]
    pieces: list[list[Shape]] = []
    if rng.random() < 0.5:
        pieces.append([_island(rng, w, h)])
    pieces += [_partition(rng, w, h) for _ in range(int(rng.integers(1, 6)))]
    n_clutter = int(rng.poisson(p.furniture * w * h / 12.0))
    pieces += [_clutter(rng, w, h) for _ in range(n_clutter)]
    # turned before the checks: a turned raster differs cell by cell from the plain one
    angle = float(rng.uniform(-0.08, 0.08)) if rng.random() < 0.3 else 0.0
    centre = (w / 2, h / 2)
    floor = [rotate_shape(outer, angle, centre)]
    walls = [rotate_shape(s, angle, centre) for s in walls]
    base = Layout(name="floorplan", floor=tuple(floor), walls=tuple(walls))
    groups = [
        [Item(f"piece{i}_{j}", rotate_shape(g, angle, centre)) for j, g in enumerate(group)]
        for i, group in enumerate(pieces)
    ]

    def connected(items: list[Item]) -> bool:
        """No pocket the robot fits into is cut off, nor any place behind a way narrower than a passage."""
        radii = (p.robot_radius_m, PASSAGE_M / 2)
        return _one_region_at(replace(base, obstacles=tuple(items)), radii, p.resolution)

    def keep(kept: list[Item], todo: list[list[Item]]) -> list[Item]:
        """``kept`` plus the groups of ``todo`` kept in order: all at once if they pass together (the
        common case: one check), else each half in turn; a group that fails alone is dropped."""
        both = [*kept, *(it for g in todo for it in g)]
        if connected(both):
            return both
        if len(todo) == 1:
            return kept
        half = len(todo) // 2
        return keep(keep(kept, todo[:half]), todo[half:])

    kept = keep([], groups) if groups else []
    spawn = _free_spawn(replace(base, obstacles=tuple(kept)), rng, p)
    return _finish(f"floorplan:{seed}", floor, walls, kept, spawn, p)


def _free_spawn(layout: Layout, rng: np.random.Generator, p: GeneratorParams) -> tuple[float, float]:
    """A spawn drawn among the cells at least 0.5 m from anything solid (the corner of one)."""
    grid = rasterise(layout, p.resolution)
    ok = grid.clearance_m(cap_m=0.55, at_least=0.5)
    cells = np.flatnonzero(ok.ravel())
    if cells.size == 0:
        raise RuntimeError(f"generator {layout.name}: no cell 0.5 m clear of the walls")
    c = int(cells[int(rng.integers(cells.size))])
    x, y = grid.cell_to_world(c % grid.width, c // grid.width)
    # on a grid line: shifting the plan by a whole number of cells leaves its raster as it was checked
    res = p.resolution
    return round(math.floor(float(x) / res) * res, 6), round(math.floor(float(y) / res) * res, 6)
