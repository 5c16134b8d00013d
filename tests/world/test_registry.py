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
