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
    b = generate(kind, 4)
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
