import numpy as np
import pytest
from scipy import ndimage

from explorl.core.errors import ConfigError
from explorl.world.generators import GENERATORS, GeneratorParams, generate
from explorl.world.world import world_from_layout

SEEDS = range(25)


@pytest.mark.parametrize("kind", list(GENERATORS))
@pytest.mark.parametrize("seed", SEEDS)
def test_generated_world_connected_with_free_spawn(kind, seed):
    world = world_from_layout(generate(kind, seed), seed=seed)
    free = world.truth.data == 0
    assert world.truth.value_at(world.spawn.x, world.spawn.y) == 0
    assert world.clearance_at(world.spawn.x, world.spawn.y) >= 0.15
    _, n_free = ndimage.label(free)
    assert n_free == 1, "free space must be one piece"
    cspace = world.reachable_free(0.15)
    assert cspace.any()
    # configuration space: no second region bigger than a crumb
    labels, n = ndimage.label(world.clearance >= 0.15)
    sizes = np.bincount(labels.ravel())[1:] * world.truth.cell_area_m2
    assert sorted(sizes)[-2] <= 0.05 if n > 1 else True
    assert len(world.landmarks) > 100


@pytest.mark.parametrize("kind", list(GENERATORS))
def test_generators_are_seeded(kind):
    a = generate(kind, 4)
    b = generate.__wrapped__(kind, 4)  # a fresh build, not the kept layout
    c = generate(kind, 5)
    assert a == b
    assert a != c


def test_size_parameters_change_the_world():
    small = world_from_layout(generate("house", 1, GeneratorParams(width_m=8, height_m=6)))
    big = world_from_layout(generate("house", 1, GeneratorParams(width_m=16, height_m=12)))
    assert big.free_area_m2() > 3 * small.free_area_m2()
    with pytest.raises(ConfigError):
        GeneratorParams(width_m=1)
    with pytest.raises(ConfigError):
        generate("castle", 0)


def test_house_has_rooms_and_furniture():
    layout = generate("house", 2)
    assert len(layout.walls) >= 4
    assert any("table" in it.name or "piece" in it.name for it in layout.obstacles)


def _cspace_connected_by_labels(layout, radius: float, resolution: float) -> bool:
    """The check as it was: a label per cell over the whole raster (the reference)."""
    import numpy as np
    from scipy import ndimage

    from explorl.core.types import CellState
    from explorl.world.layout import rasterise

    grid = rasterise(layout, resolution)
    if ndimage.label(grid.data == CellState.FREE)[1] != 1:
        return False
    labels, n = ndimage.label(grid.clearance_m() >= radius)
    ix, iy = grid.world_to_cell(layout.spawn.x, layout.spawn.y)
    if n == 0 or labels[int(iy), int(ix)] == 0:
        return False
    sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:] * resolution**2
    sizes[int(labels[int(iy), int(ix)]) - 1] = 0.0
    return not (n > 1 and sizes.max() > 0.05)


def test_the_bounded_memory_connectivity_check_agrees_with_labels() -> None:
    from explorl.core.types import Pose2
    from explorl.world.generators import _cspace_connected
    from explorl.world.layout import Item, Layout
    from explorl.world.shapes import Rect

    room = (Rect(-1.0, -1.0, 3.0, 2.0),)
    cases = {
        "one room": Layout("a", room, spawn=Pose2(0.0, 0.0, 0.0)),
        "two free regions": Layout("b", (*room, Rect(5.0, 0.0, 6.0, 1.0)), spawn=Pose2(0.0, 0.0, 0.0)),
        "a pocket behind a gap narrower than the robot": Layout(
            "c",
            room,
            walls=(Rect(1.5, -1.0, 1.6, 0.9), Rect(1.5, 1.1, 1.6, 2.0)),
            spawn=Pose2(0.0, 0.0, 0.0),
        ),
        "a crumb of cspace in a corner": Layout(
            "d", room, obstacles=(Item("box", Rect(2.4, 1.4, 2.7, 1.8)),), spawn=Pose2(0.0, 0.0, 0.0)
        ),
        "spawn in the inflation": Layout("e", room, spawn=Pose2(-0.95, 0.0, 0.0)),
    }
    got = {k: _cspace_connected(v, 0.15, 0.05) for k, v in cases.items()}
    assert got == {k: _cspace_connected_by_labels(v, 0.15, 0.05) for k, v in cases.items()}
    assert got["one room"] and not got["two free regions"] and not got["spawn in the inflation"]
    assert not got["a pocket behind a gap narrower than the robot"]


def test_a_kept_layout_is_the_one_a_fresh_generation_builds() -> None:
    """`generate` keeps its layouts: the kept one equals a fresh build, and a new size is a new layout."""
    kept = generate("office", 3)
    assert generate("office", 3) is kept
    assert generate.__wrapped__("office", 3) == kept
    bigger = generate("office", 3, GeneratorParams(width_m=30.0, height_m=24.0))
    assert (
        bigger != kept
        and generate.__wrapped__("office", 3, GeneratorParams(width_m=30.0, height_m=24.0)) == bigger
    )


def test_the_connectivity_check_without_a_spawn() -> None:
    """A plan whose spawn is not drawn yet: one configuration-space region at each radius, wherever."""
    from explorl.core.types import Pose2
    from explorl.world.floorplan import _one_region_at
    from explorl.world.generators import _cspace_connected
    from explorl.world.layout import Item, Layout
    from explorl.world.shapes import Rect

    room = (Rect(-1.0, -1.0, 3.0, 2.0),)
    outside = Pose2(-0.95, 0.0, 0.0)  # in the inflation: the spawn check fails, the spawn-free one does not
    one = Layout("a", room, spawn=outside)
    assert not _cspace_connected(one, 0.15, 0.05) and _one_region_at(one, (0.15, 0.35), 0.05)
    cut = Layout("b", room, obstacles=(Item("wall", Rect(1.0, -1.0, 1.1, 2.0)),), spawn=outside)
    assert not _one_region_at(cut, (0.15,), 0.05)
    crumb = Layout("c", room, obstacles=(Item("box", Rect(2.4, 1.4, 2.7, 1.8)),), spawn=outside)
    assert _one_region_at(crumb, (0.15,), 0.05)  # a crumb is not a second region
    # a 0.5 m way into the room's east end: the robot passes, a 0.35 m disc does not
    narrow = Layout(
        "d",
        room,
        obstacles=(Item("w1", Rect(1.5, -1.0, 1.6, 0.25)), Item("w2", Rect(1.5, 0.75, 1.6, 2.0))),
        spawn=outside,
    )
    assert _one_region_at(narrow, (0.15,), 0.05) and not _one_region_at(narrow, (0.15, 0.35), 0.05)


def test_floorplan_is_an_open_plan_with_an_irregular_outline_and_clutter() -> None:
    """What sets ``floorplan`` apart from the room-and-door generators, over 25 seeds: corners cut out
    of the outline (so the floor fills less of its box), thin free-standing pieces at any angle
    (polygons), table legs too small to block the robot's view, and now and then a turned plan."""
    from explorl.world.floorplan import floorplan
    from explorl.world.shapes import Circle, Polygon, Rect

    layouts = [generate("floorplan", s) for s in SEEDS]
    assert floorplan(7) == generate("floorplan", 7)  # a fresh build, not the kept one
    assert floorplan(7) != floorplan(8)
    fill = []
    for lay in layouts:
        world = world_from_layout(lay)
        x0, y0, x1, y1 = lay.bbox()
        fill.append(world.free_area_m2() / ((x1 - x0) * (y1 - y0)))
    assert np.mean(fill) < 0.85 and min(fill) > 0.35  # house, office, maze: 0.93-0.95 at seeds 0-9
    assert sum(bool(lay.walls) for lay in layouts) >= 15  # notches
    shapes = [it.shape for lay in layouts for it in lay.obstacles]
    assert sum(isinstance(s, Polygon) for s in shapes) >= 100
    legs = [s for s in shapes if isinstance(s, Rect) and s.area() < 0.02]
    assert len(legs) >= 40
    assert any(isinstance(s, Circle) for s in shapes)
    turned = [lay for lay in layouts if isinstance(lay.floor[0], Polygon)]
    assert 2 <= len(turned) <= 15


@pytest.mark.parametrize("seed", SEEDS)
def test_floorplan_leaves_ways_the_planner_can_pass(seed) -> None:
    """Every place of a floorplan is reachable by a 0.35 m disc (ways of 0.7 m, beyond the planner's
    0.2 m lethal radius and its noise), not only by the robot's 0.15 m: one region of that
    configuration space, crumbs aside, and it holds the spawn's neighbourhood."""
    world = world_from_layout(generate("floorplan", seed), seed=seed)
    labels, n = ndimage.label(world.clearance >= 0.35)
    sizes = np.bincount(labels.ravel())[1:] * world.truth.cell_area_m2
    assert n >= 1 and np.count_nonzero(sizes > 0.05) == 1
    assert world.clearance_at(world.spawn.x, world.spawn.y) >= 0.45


def test_a_partial_wall_starts_on_its_side_and_its_pieces_lie_on_one_line() -> None:
    """``_partition``: each piece of a wall (two around a door) on the one line from a point of the
    outline, on every side and at every angle."""
    from explorl.world.floorplan import _partition

    w, h = 16.0, 12.0
    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(400):
        pieces = _partition(rng, w, h)
        pts = np.array([pt for poly in pieces for pt in poly.points])
        centres = np.array([np.mean(poly.points, axis=0) for poly in pieces])
        x, y = pts[:, 0], pts[:, 1]
        gaps = [abs(x).min(), abs(x - w).min(), abs(y).min(), abs(y - h).min()]
        side = int(np.argmin(gaps))
        assert gaps[side] < 0.1  # the wall starts on the outline
        # every piece's long axis passes through the others' centres
        poly = pieces[0].points
        axis = np.subtract(poly[1], poly[0])
        axis /= np.linalg.norm(axis)
        for c in centres[1:]:
            off = np.subtract(c, centres[0])
            assert abs(off[0] * axis[1] - off[1] * axis[0]) < 1e-9
        folded = float(np.arctan2(axis[1], axis[0])) % (np.pi / 2)
        seen.add((side, len(pieces) == 2, min(folded, np.pi / 2 - folded) > 1e-6))
    assert {(s, True, True) for s in range(4)} <= seen  # doors and angles on every side were drawn
