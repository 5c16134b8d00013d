import numpy as np

from explorl.world.landmarks import LandmarkConfig, place_landmarks
from explorl.world.layouts import aws_house
from explorl.world.world import world_from_layout


def test_landmarks_lie_on_obstacle_boundaries(box_grid):
    lm = place_landmarks(box_grid, seed=0)
    assert len(lm) > 20
    # every landmark is in a free cell and a solid cell lies just behind it
    ix, iy = box_grid.world_to_cell(lm.xy[:, 0], lm.xy[:, 1])
    assert (box_grid.data[iy, ix] == 0).all()
    behind = lm.xy - lm.normal * 0.03
    bx, by = box_grid.world_to_cell(behind[:, 0], behind[:, 1])
    assert (box_grid.data[by, bx] == 100).all()


def test_landmarks_seeded(box_grid):
    a = place_landmarks(box_grid, seed=3)
    b = place_landmarks(box_grid, seed=3)
    c = place_landmarks(box_grid, seed=4)
    np.testing.assert_array_equal(a.xy, b.xy)
    assert len(a) != len(c) or not np.allclose(a.xy, c.xy)


def test_texture_density_varies_and_low_texture_regions_are_bare():
    world = world_from_layout(aws_house(), seed=0)
    dens = world.landmarks.surface_density
    assert dens.max() > 10 * dens.min()  # some surfaces are nearly featureless
    # the blank east wall of the east lounge (4.5 m) carries far fewer landmarks than a textured wall
    xy = world.landmarks.xy
    in_blank = (xy[:, 0] > 9.2) & (xy[:, 1] > -1.5) & (xy[:, 1] < 3.0)
    expected_if_textured = 4.5 * LandmarkConfig().density_per_m
    assert in_blank.sum() <= 0.2 * expected_if_textured
    cfg = LandmarkConfig(density_per_m=20.0)
    denser = place_landmarks(world.truth, 0, cfg)
    assert len(denser) > 1.5 * len(world.landmarks)


def test_the_solid_mask_is_the_truths_bytes_not_a_copy() -> None:
    from explorl.world.registry import load_world

    world = load_world("house:2")
    solid = world.solid
    assert solid.dtype == np.uint8 and np.shares_memory(solid, world.truth.data)
    assert np.array_equal(solid != 0, world.truth.solid_mask() != 0)


def test_the_face_scan_is_the_masks_nonzero() -> None:
    from explorl.world.landmarks import _DIRS, _faces

    rng = np.random.default_rng(3)
    truth = rng.choice(np.array([0, 0, 0, 100, -1], dtype=np.int8), size=(37, 53))
    solid = truth != 0
    padded = np.ones((39, 55), dtype=bool)  # outside the map is solid
    padded[1:-1, 1:-1] = solid
    for d, iy, ix in _faces(truth):
        dx, dy = _DIRS[d]
        ref_y, ref_x = np.nonzero(~solid & padded[1 + dy : 38 + dy, 1 + dx : 54 + dx])
        assert np.array_equal(iy, ref_y) and np.array_equal(ix, ref_x)
