import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from explorl.core.errors import MapFormatError
from explorl.core.rng import make_rng, spawn_seeds
from explorl.core.types import Pose2, wrap_angle

coords = st.floats(-50, 50, allow_nan=False)
angles = st.floats(-10, 10, allow_nan=False)


@given(coords, coords, angles, coords, coords, angles)
def test_pose_compose_inverse_round_trip(x1, y1, a1, x2, y2, a2):
    a, b = Pose2(x1, y1, a1), Pose2(x2, y2, a2)
    back = a.compose(a.between(b))
    assert back.x == pytest.approx(b.x, abs=1e-9)
    assert back.y == pytest.approx(b.y, abs=1e-9)
    assert wrap_angle(back.yaw - b.yaw) == pytest.approx(0.0, abs=1e-9)


@given(coords, coords, angles, coords, coords, angles)
def test_between_is_inverse_then_compose_to_the_bit(x1, y1, a1, x2, y2, a2):
    # between is written out for speed; episodes stay bit-identical only if it rounds as the two steps do
    a, b = Pose2(x1, y1, a1), Pose2(x2, y2, a2)
    assert a.between(b) == a.inverse().compose(b)


@given(angles)
def test_wrap_angle_range(a):
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)


def test_named_streams_are_stable_and_independent():
    a1 = make_rng(3, "odometry").random(5)
    a2 = make_rng(3, "odometry").random(5)
    b = make_rng(3, "landmarks").random(5)
    np.testing.assert_array_equal(a1, a2)
    assert not np.allclose(a1, b)
    assert spawn_seeds(1, 4) == spawn_seeds(1, 4)
    assert len(set(spawn_seeds(1, 50))) == 50
    with pytest.raises(ValueError):
        make_rng(-1)


def test_map_format_error_names_file_and_field(tmp_path):
    err = MapFormatError(tmp_path / "map.yaml", "resolution", "must be > 0")
    assert str(err) == f"{tmp_path / 'map.yaml'}: resolution: must be > 0"


def test_pose2_with_its_own_init_is_still_a_frozen_value() -> None:
    import dataclasses
    import pickle

    import pytest

    p = Pose2(1.0, 2.0, 0.5)
    assert p == Pose2(x=1.0, y=2.0, yaw=0.5) and hash(p) == hash(Pose2(1.0, 2.0, 0.5))
    assert (p.x, p.y, p.yaw) == (1.0, 2.0, 0.5) and repr(p) == "Pose2(x=1.0, y=2.0, yaw=0.5)"
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.x = 3.0  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(p)) == p
    assert dataclasses.replace(p, yaw=0.0) == Pose2(1.0, 2.0, 0.0)
    assert dataclasses.asdict(p) == {"x": 1.0, "y": 2.0, "yaw": 0.5}
    assert not hasattr(p, "__dict__")
