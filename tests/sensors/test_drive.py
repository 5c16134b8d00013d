import numpy as np

from explorl.core.config import OdometryNoiseConfig
from explorl.sim.drive import scripted_drive
from explorl.world.layouts import aws_house
from explorl.world.world import world_from_layout


def test_house_route_completes_without_collision_and_is_seeded():
    world = world_from_layout(aws_house())
    a = scripted_drive(world, seed=3, duration_s=600)
    assert a.finished and a.collisions == 0
    assert a.distance_m > 40
    assert a.landmarks_seen.mean() > 10
    # the robot keeps its limits along the whole route
    step = np.hypot(*np.diff(a.true_poses[:, :2], axis=0).T)
    assert step.max() <= 0.2 * 0.1 + 1e-9
    b = scripted_drive(world, seed=3, duration_s=600)
    np.testing.assert_array_equal(a.odom_poses, b.odom_poses)
    np.testing.assert_array_equal(a.landmarks_seen, b.landmarks_seen)
    perfect = scripted_drive(world, seed=3, duration_s=600, odometry_config=OdometryNoiseConfig(perfect=True))
    np.testing.assert_allclose(perfect.odom_poses, perfect.true_poses, atol=1e-9)
    drift = np.hypot(*(a.odom_poses[-1, :2] - a.true_poses[-1, :2]))
    assert drift > 0.05
