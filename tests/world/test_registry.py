import pytest

from explorl.core.errors import ExplorlError
from explorl.core.types import Pose2
from explorl.world.map_io import save_map
from explorl.world.registry import RegisteredMap, load_world, read_registry, register_map


def test_specs_resolve(tmp_path):
    assert load_world("aws_house").name == "aws_house"
    assert load_world("maze:3").name == "maze:3"
    with pytest.raises(ExplorlError, match="unknown world"):
        load_world("atlantis")
    with pytest.raises(ExplorlError, match="integer"):
        load_world("house:x")


def test_generator_sizes_in_the_spec() -> None:
    small, big = load_world("house:3"), load_world("house:3@18x13.5")
    assert small.name == "house:3" and big.name == "house:3@18x13.5"
    assert load_world("house:3@12x9").name == "house:3"  # the default size: the plain name
    assert big.truth.free_area_m2() > 1.8 * small.truth.free_area_m2()
    for bad, why in (
        ("house:3@16", "WIDTHxHEIGHT"),
        ("maze:1@3x3", ">= 4"),
        ("office:2@ax1", "WIDTHxHEIGHT"),
    ):
        with pytest.raises(ExplorlError, match=why):
            load_world(bad)


def test_registered_map_round_trip(tmp_path):
    world = load_world("office:2")
    path = save_map(world.truth, tmp_path / "office" / "map.yaml")
    register_map(tmp_path / "ws", RegisteredMap("my_office", str(path), (0.0, 0.0, 0.0)))
    assert "my_office" in read_registry(tmp_path / "ws")
    again = load_world("my_office", workspace=tmp_path / "ws")
    assert (again.truth.data == world.truth.data).all()
    assert load_world(str(path), start=Pose2(0, 0, 0)).truth.data.shape == world.truth.data.shape
    with pytest.raises(ExplorlError, match="reserved"):
        register_map(tmp_path / "ws", RegisteredMap("aws_house", str(path)))
