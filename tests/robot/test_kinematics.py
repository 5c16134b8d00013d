import math

import numpy as np
import pytest

from explorl.core.config import OdometryNoiseConfig, RobotConfig
from explorl.core.errors import ConfigError
from explorl.core.rng import make_rng
from explorl.core.types import Pose2
from explorl.robot.kinematics import DiffDriveRobot, integrate_unicycle
from explorl.robot.odometry import Odometry, compose_motion, decompose_motion
from explorl.world.landmarks import place_landmarks
from explorl.world.world import World


def _robot(box_grid, start=Pose2(0.0, 0.0, 0.0), cfg=None):
    world = World("box", box_grid, place_landmarks(box_grid, 0), start)
    return DiffDriveRobot(cfg or RobotConfig(), world.clearance_at, start)


def test_speed_and_acceleration_limits(box_grid):
    robot = _robot(box_grid)
    cfg = robot.config
    dt = 0.1
    prev_v = prev_w = 0.0
    for _ in range(30):
        s = robot.step(5.0, 5.0, dt)
        assert s.v <= cfg.max_linear_speed_mps + 1e-12
        assert abs(s.w) <= cfg.max_angular_speed_rps + 1e-12
        assert s.v - prev_v <= cfg.max_linear_accel_mps2 * dt + 1e-12
        assert abs(s.w - prev_w) <= cfg.max_angular_accel_rps2 * dt + 1e-12
        prev_v, prev_w = s.v, s.w
    assert robot.state.v == pytest.approx(0.2)
    assert robot.state.w == pytest.approx(0.5)
    # no reverse by default
    for _ in range(10):
        robot.step(-1.0, 0.0, dt)
    assert robot.state.v >= 0.0


def test_unicycle_arc_is_exact():
    p = integrate_unicycle(Pose2(0, 0, 0), 0.2, 0.5, math.pi / 0.5)  # half circle of radius 0.4
    assert p.x == pytest.approx(0.0, abs=1e-9)
    assert p.y == pytest.approx(0.8, abs=1e-9)


def test_collision_stops_at_wall(box_grid):
    # box interior x in (-0.95, 2.95); drive east at y = 0 towards the wall at x = 2.95
    robot = _robot(box_grid, Pose2(2.0, 0.5, 0.0))
    for _ in range(200):
        robot.step(0.2, 0.0, 0.1)
    assert robot.state.collided
    assert robot.pose.x <= 2.95 - 0.15 + 1e-9
    assert robot.pose.x > 2.95 - 0.15 - 0.03
    assert robot.is_free(robot.pose)


def test_bad_robot_config():
    with pytest.raises(ConfigError, match="max_linear_speed_mps"):
        RobotConfig(max_linear_speed_mps=0)


def test_motion_decomposition_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(100):
        a = Pose2(*rng.uniform(-3, 3, 2), rng.uniform(-3, 3))
        b = Pose2(*rng.uniform(-3, 3, 2), rng.uniform(-3, 3))
        c = compose_motion(a, *decompose_motion(a, b))
        assert c.x == pytest.approx(b.x, abs=1e-9) and c.y == pytest.approx(b.y, abs=1e-9)
        assert math.cos(c.yaw - b.yaw) == pytest.approx(1.0, abs=1e-9)


def _drive_square(odom: Odometry, laps: int = 3) -> tuple[Pose2, Pose2]:
    pose = Pose2(0, 0, 0)
    for _ in range(laps * 4):
        for _ in range(50):  # 2 m forward in 2 cm steps
            pose = integrate_unicycle(pose, 0.2, 0.0, 0.1)
            odom.update(pose)
        for _ in range(31):  # ~90° turn
            pose = integrate_unicycle(pose, 0.0, 0.5, 0.1)
            odom.update(pose)
    return pose, odom.pose


def test_perfect_odometry_equals_truth():
    truth, est = _drive_square(Odometry(OdometryNoiseConfig(perfect=True), Pose2(0, 0, 0), make_rng(0)))
    assert est.x == pytest.approx(truth.x, abs=1e-9) and est.y == pytest.approx(truth.y, abs=1e-9)


def test_noisy_odometry_drifts_and_is_seeded():
    errs = []
    for seed in range(20):
        truth, est = _drive_square(Odometry(OdometryNoiseConfig(), Pose2(0, 0, 0), make_rng(seed)))
        errs.append(math.hypot(est.x - truth.x, est.y - truth.y))
    assert np.mean(errs) > 0.05  # 24 m driven: clearly drifted
    a = _drive_square(Odometry(OdometryNoiseConfig(), Pose2(0, 0, 0), make_rng(7)))[1]
    b = _drive_square(Odometry(OdometryNoiseConfig(), Pose2(0, 0, 0), make_rng(7)))[1]
    assert a == b


def test_drift_does_not_depend_on_step_size():
    cfg = OdometryNoiseConfig(rot_per_rot=0.0, rot_per_trans=0.0, trans_per_trans=0.05, trans_per_rot=0.0)

    def final_x_error(n_steps: int, seed: int) -> float:
        odom = Odometry(cfg, Pose2(0, 0, 0), make_rng(seed))
        for k in range(1, n_steps + 1):
            odom.update(Pose2(10.0 * k / n_steps, 0.0, 0.0))
        return odom.pose.x - 10.0

    coarse = np.std([final_x_error(10, s) for s in range(300)])
    fine = np.std([final_x_error(500, s) for s in range(300)])
    expected = 0.05 * math.sqrt(10.0)
    assert coarse == pytest.approx(expected, rel=0.15)
    assert fine == pytest.approx(expected, rel=0.15)


@pytest.mark.parametrize("spec", ["maze:4", "office:3", "rotated"])
def test_compiled_step_is_the_python_step(spec, box_grid):
    """The compiled step of a robot on a World (collision test included) gives the Python step's
    states bit for bit, for random commands that drive into walls, turn and (allowed) reverse; the
    disc test is ``World.clearance_at >= radius`` at random points in and around the map."""
    from explorl.world.footprint import disc_clear
    from explorl.world.frame_kernels import geometry
    from explorl.world.registry import load_world
    from explorl.world.world import CLEARANCE_CAP_M

    if spec == "rotated":  # a map whose frame is turned, with clutter of every size
        data = box_grid.data.copy()
        data[10:14, 10:12] = data[40:41, 20:60] = data[5, 70] = 100
        grid = box_grid.__class__(data, 0.05, (-1.0, -1.5, 0.4))
        world = World("rotated", grid, place_landmarks(grid, 0), Pose2(0.0, 0.0, 0.0))
        start = Pose2(*grid.cell_to_world(30, 15), 0.0)
    else:
        world = load_world(spec)
        start = world.spawn
    rng = np.random.default_rng(7)
    for cfg in (RobotConfig(), RobotConfig(radius_m=0.3, allow_reverse=True)):
        py = DiffDriveRobot(cfg, world.clearance_at, start)
        comp = DiffDriveRobot(cfg, world.clearance_at, start, world=world)
        assert comp._compiled is not None and py._compiled is None
        collided = 0
        for _ in range(4000):
            v, w = float(rng.normal(0.1, 0.3)), float(rng.normal(0.0, 0.6))
            assert py.step(v, w, 0.1) == comp.step(v, w, 0.1)
            collided += py.state.collided
        assert collided > 50  # the walk did run into walls
    t, geo = world.truth, geometry(world.truth)
    corners = np.array([t.cell_to_world(0, 0), t.cell_to_world(t.width - 1, t.height - 1)])
    pts = rng.uniform(corners.min(axis=0) - 0.5, corners.max(axis=0) + 0.5, size=(4000, 2))
    for r in (0.05, 0.15, 0.3, CLEARANCE_CAP_M):
        got = [disc_clear(world.solid, geo, x, y, r, CLEARANCE_CAP_M) for x, y in pts]
        want = [world.clearance_at(x, y) >= r for x, y in pts]
        assert got == want
        if r < 0.5:  # (a 1 m clearance may not exist in the small rotated room)
            assert 0 < sum(want) < len(want)


def test_the_compiled_arc_has_the_python_arithmetics_bits():
    """integrate_unicycle runs compiled; numba's sin, cos and float % give CPython's bits, so the arc
    is the Python formula's bit for bit (straight steps, the 1e-6 rad switch and both signs)."""

    def reference(p, v, w, dt):
        wrap = lambda a: (a + math.pi) % (2.0 * math.pi) - math.pi  # noqa: E731
        if abs(w * dt) < 1e-6:
            mid = p.yaw + 0.5 * w * dt
            return Pose2(p.x + v * dt * math.cos(mid), p.y + v * dt * math.sin(mid), wrap(p.yaw + w * dt))
        r, yaw1 = v / w, p.yaw + w * dt
        return Pose2(
            p.x + r * (math.sin(yaw1) - math.sin(p.yaw)),
            p.y - r * (math.cos(yaw1) - math.cos(p.yaw)),
            wrap(yaw1),
        )

    rng = np.random.default_rng(3)
    for _ in range(20000):
        p = Pose2(*(float(a) for a in rng.normal(0.0, 20.0, 3)))
        v, dt = float(rng.normal(0.0, 0.3)), float(rng.choice([0.1, 0.05, 1.0]))
        w = float(rng.choice([rng.normal(0.0, 0.6), rng.normal(0.0, 1e-6), 0.0]))
        assert integrate_unicycle(p, v, w, dt) == reference(p, v, w, dt)
