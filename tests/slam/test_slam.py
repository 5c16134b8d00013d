"""The SLAM system end to end: accuracy against odometry, loop closures, tracking loss, perfect mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorl.core.config import (
    OccupancyConfig,
    OdometryNoiseConfig,
    RobotConfig,
    SensorsConfig,
    SlamConfig,
)
from explorl.core.errors import ConfigError
from explorl.core.rng import make_rng
from explorl.core.types import Pose2, compose_poses, relative_poses
from explorl.robot.odometry import motion_covariance
from explorl.sensors.suite import SensorSuite
from explorl.sim.drive import LiveSensors
from explorl.sim.slam_drive import make_slam, run_slam_drive
from explorl.slam import TrackingState
from explorl.slam.metrics import ate, rigid_fit, rpe, to_world
from explorl.slam.tracking import refine_pose
from explorl.world.landmarks import LandmarkConfig
from explorl.world.layout import Layout
from explorl.world.registry import load_world
from explorl.world.shapes import Rect
from explorl.world.world import World, world_from_layout


@pytest.fixture(scope="module")
def house_run():
    world = load_world("aws_house")
    report, slam, drive = run_slam_drive(world, duration_s=600.0, seed=0)
    return world, report, slam, drive


def test_slam_beats_odometry_and_closes_loops_on_the_house_route(house_run) -> None:
    """The issue's check: SLAM ATE < 0.5 x odometry ATE on a route that revisits the start, and >= 1 loop
    closure."""
    _world, report, slam, drive = house_run
    assert drive.collisions == 0
    assert report.odometry_ate_m > 0.3  # the default noise really drifts
    assert report.ate_m < 0.5 * report.odometry_ate_m
    assert report.loop_closures >= 1
    kinds = [e.kind for e in slam.events]
    assert kinds.count("loop_closure") == report.loop_closures
    assert slam.rebuild_seconds  # a loop closure rebuilt the map


def test_covisibility_graph_of_the_house_run_is_connected_and_weighted(house_run) -> None:
    _, report, slam, _ = house_run
    g = slam.graph()
    assert g.n_nodes == report.keyframes
    odo = g.edges_of("odometry")
    assert len(odo) == g.n_nodes - 1
    assert all(e.j == e.i + 1 and e.weight > 0 for e in odo)
    covis = g.edges_of("covisibility")
    assert covis and all(e.shared >= slam.config.covisibility_min_shared and e.weight > 0 for e in covis)
    assert math.isfinite(g.log_spanning_trees())
    # a revisit links keyframes far apart in time, not just neighbours
    assert max(e.j - e.i for e in covis) > 50


def test_a_lower_covisibility_threshold_on_request_equals_the_slam_built_with_it(house_run) -> None:
    """``graph(min_shared=3)`` adds the weaker pairs; it is the graph a SLAM configured with
    threshold 3 records (the estimate does not depend on the threshold), edge for edge."""
    world, _, slam, _ = house_run
    config = SlamConfig(covisibility_min_shared=3)
    _, slam3, _ = run_slam_drive(world, duration_s=600.0, seed=0, config=config)
    key = lambda e: (e.kind, e.i, e.j)  # noqa: E731
    built = sorted(slam3.graph().edges, key=key)
    asked = sorted(slam.graph(3).edges, key=key)
    assert [key(e) for e in asked] == [key(e) for e in built]
    assert len(asked) > 3 * len(slam.graph().edges_of("covisibility"))  # really denser
    np.testing.assert_allclose([e.weight for e in asked], [e.weight for e in built], rtol=1e-9)
    assert slam.graph(3).edges == slam.graph(3).edges  # each edge computed once, then the same objects
    stricter = slam.graph(15).edges_of("covisibility")
    assert stricter and all(e.shared >= 15 for e in stricter)
    with pytest.raises(ConfigError, match="covisibility threshold"):
        slam.graph(1)


def test_same_seed_same_result() -> None:
    world = load_world("aws_house")
    a, sa, _ = run_slam_drive(world, duration_s=60.0, seed=5)
    b, sb, _ = run_slam_drive(world, duration_s=60.0, seed=5)
    assert a.ate_m == b.ate_m and a.keyframes == b.keyframes
    np.testing.assert_array_equal(sa.keyframe_poses(), sb.keyframe_poses())
    np.testing.assert_array_equal(sa.occupancy.logodds, sb.occupancy.logodds)


def test_perfect_mode_keyframes_are_the_truth_in_the_map_frame() -> None:
    layout = Layout(
        name="offset_room",
        floor=(Rect(-1.0, -1.0, 6.0, 4.0),),
        obstacles=(),
        spawn=Pose2(1.0, 0.5, 0.6),
        route=((1.0, 0.5), (4.5, 2.5), (4.5, 0.0), (1.0, 0.5)),
    )
    world = world_from_layout(layout, seed=1)
    report, slam, _ = run_slam_drive(
        world, duration_s=120.0, config=SlamConfig(perfect=True), repeat_route=False
    )
    assert slam.backend is None
    truth = slam.keyframe_truth()
    est_in_map = relative_poses(world.spawn.as_array(), truth)
    np.testing.assert_allclose(slam.keyframe_poses(), est_in_map, atol=1e-12)
    assert report.ate_m < 1e-9
    assert report.map.free_iou > 0.95  # the map frame is the start pose, resampled correctly


def _featureless_room() -> World:
    """A 6 m x 4 m room whose east wall is blank; every other surface is textured."""
    layout = Layout(
        name="blank_wall_room",
        floor=(Rect(-1.0, -2.0, 5.0, 2.0),),
        spawn=Pose2(4.3, 0.0, math.pi),
        low_texture=(Rect(4.9, -2.5, 5.6, 2.5),),
    )
    return world_from_layout(
        layout, seed=0, landmark_config=LandmarkConfig(featureless_fraction=0.0, featureless_factor=0.0)
    )


def _run_poses(world: World, poses: list[Pose2], rates: list[float], config: SlamConfig | None = None):
    slam = make_slam(world, config, odometry=OdometryNoiseConfig(perfect=True))
    feed = LiveSensors(SensorSuite(world, SensorsConfig()), make_rng(0, "sensors"))
    slam.start(poses[0], poses[0])
    states = []
    for k, (pose, w) in enumerate(zip(poses, rates, strict=True)):
        feed.move(pose, w)
        slam.step(0.1 * (k + 1), pose, feed, truth=pose)
        states.append(slam.state)
    return slam, states


def _turn(start: float, end: float, rate: float, x: float = 4.3) -> tuple[list[Pose2], list[float]]:
    n = max(1, round(abs(end - start) / (rate * 0.1)))
    yaws = np.linspace(start, end, n + 1)[1:]
    return [Pose2(x, 0.0, float(y)) for y in yaws], [math.copysign(rate, end - start)] * n


def test_facing_a_featureless_wall_loses_tracking_and_turning_back_recovers() -> None:
    world = _featureless_room()
    hold = [Pose2(4.3, 0.0, math.pi)] * 10
    away, w_away = _turn(math.pi, 2 * math.pi, 0.3)  # turn (slowly: no blur) to face the blank east wall
    stare = [Pose2(4.3, 0.0, 2 * math.pi)] * 20
    back, w_back = _turn(2 * math.pi, math.pi, 0.3)
    poses = hold + away + stare + back
    rates = [0.0] * 10 + w_away + [0.0] * 20 + w_back
    slam, states = _run_poses(world, poses, rates)
    kinds = [e.kind for e in slam.events]
    assert kinds[0] == "initialised"
    assert "lost" in kinds and "relocalised" in kinds[kinds.index("lost") :]
    i_stare = 10 + len(away)
    assert states[i_stare + 19] is TrackingState.LOST  # staring at the blank wall
    assert states[-1] is TrackingState.OK
    # while lost, no keyframes are made
    lost_at = next(e for e in slam.events if e.kind == "lost")
    back_at = next(e for e in slam.events if e.kind == "relocalised")
    kt = slam.keyframe_times()
    assert not np.any((kt > lost_at.t) & (kt < back_at.t))


def test_spinning_fast_blurs_the_camera_and_loses_tracking() -> None:
    world = _featureless_room()
    cfg = RobotConfig()
    assert SensorsConfig().camera.detection_probability(1.0) == 0.0
    hold = [Pose2(4.3, 0.0, math.pi)] * 10
    spin, w_spin = _turn(math.pi, math.pi + 2.0, 1.0)  # faster than the blur limit (0.8 rad/s)
    settle = [Pose2(4.3, 0.0, math.pi + 2.0)] * 5
    back, w_back = _turn(math.pi + 2.0, math.pi, 0.3)
    _slam, states = _run_poses(world, hold + spin + settle + back, [0.0] * 10 + w_spin + [0.0] * 5 + w_back)
    assert cfg.max_angular_speed_rps < 0.8  # the robot itself cannot spin this fast; the test drives poses
    assert TrackingState.LOST in states[10 : 10 + len(spin)]
    assert states[-1] is TrackingState.OK


def test_refine_pose_recovers_the_pose_from_exact_measurements() -> None:
    rng = np.random.default_rng(0)
    true = np.array([1.0, -0.5, 0.3])
    lms = rng.uniform([-3, -3], [5, 4], size=(15, 2))
    d = lms - true[:2]
    ranges = np.hypot(d[:, 0], d[:, 1])
    bearings = np.arctan2(d[:, 1], d[:, 0]) - true[2]
    got = refine_pose(true + np.array([0.15, -0.1, 0.05]), lms, ranges, bearings, 0.01, 0.02, 0.01)
    np.testing.assert_allclose(got, true, atol=1e-7)


def test_refine_pose_shrugs_off_an_outlier() -> None:
    rng = np.random.default_rng(1)
    true = np.array([0.0, 0.0, 0.0])
    lms = rng.uniform([1, -3], [5, 3], size=(20, 2))
    ranges = np.hypot(lms[:, 0], lms[:, 1])
    bearings = np.arctan2(lms[:, 1], lms[:, 0])
    ranges[3] += 2.0  # a wrong association
    got = refine_pose(true + 0.05, lms, ranges, bearings, 0.01, 0.02, 0.01)
    assert np.abs(got[:2]).max() < 0.02


def test_motion_covariance() -> None:
    cfg = OdometryNoiseConfig()
    floor = (0.005, 0.005, 0.002)
    short = motion_covariance(Pose2(0.5, 0.0, 0.0), 0.5, 0.0, cfg, floor)
    long = motion_covariance(Pose2(2.0, 0.0, 0.0), 2.0, 0.0, cfg, floor)
    assert np.all(np.linalg.eigvalsh(short) > 0)
    assert np.linalg.det(long) > np.linalg.det(short)
    assert short[0, 0] == pytest.approx(cfg.trans_per_trans**2 * 0.5 + floor[0] ** 2)
    perfect = motion_covariance(Pose2(2.0, 0.0, 0.0), 2.0, 1.0, OdometryNoiseConfig(perfect=True), floor)
    np.testing.assert_allclose(perfect, np.diag(np.square(floor)))
    # the along-track axis follows the displacement
    sideways = motion_covariance(Pose2(0.0, 1.0, 0.0), 1.0, 0.0, cfg)
    assert sideways[1, 1] == pytest.approx(cfg.trans_per_trans**2)
    # the SLAM computes the turned covariance once per keyframe and adds each floor to it: the same
    # additions as motion_covariance's, bit for bit (sign of zero included)
    from explorl.robot.odometry import motion_covariances

    rng = np.random.default_rng(5)
    for _ in range(200):
        d = Pose2(*rng.uniform(-2, 2, 2), rng.uniform(-3, 3))
        path, turn = abs(rng.normal()), abs(rng.normal())
        for c in (cfg, OdometryNoiseConfig(perfect=True)):
            both = motion_covariances(d, path, turn, c, ((0.0, 0.0, 0.0), floor))
            for fl, got in zip(((0.0, 0.0, 0.0), floor), both, strict=True):
                ref = motion_covariance(d, path, turn, c, fl)
                assert np.array_equal(got, ref) and np.array_equal(np.signbit(got), np.signbit(ref))


def test_ate_and_rpe_by_hand() -> None:
    truth = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    assert ate(truth, truth, Pose2(0, 0, 0)) == 0.0
    shifted = truth + np.array([0.0, 0.3, 0.0])
    assert ate(shifted, truth, Pose2(0, 0, 0)) == pytest.approx(0.3)
    assert rpe(shifted, truth).trans_rmse_m == pytest.approx(0.0, abs=1e-12)
    stretched = truth * np.array([1.1, 1.0, 1.0])
    assert rpe(stretched, truth).trans_rmse_m == pytest.approx(0.1)
    # estimates live in the map frame: a start pose moves them into the world
    start = Pose2(1.0, 2.0, math.pi / 2)
    world_truth = np.array([[1.0, 2.0, math.pi / 2], [1.0, 3.0, math.pi / 2]])
    assert ate(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), world_truth, start) == pytest.approx(
        0.0, abs=1e-12
    )


def test_the_rigid_fit_takes_out_the_map_frames_turn_and_keeps_the_rest_of_the_error() -> None:
    """A trajectory turned by 3 degrees about the start and shifted has a large ATE by the start pose
    and none after the fit, which names the turn; noise on top stays in the fitted ATE; a mirrored
    trajectory is not fitted by a reflection."""
    rng = np.random.default_rng(0)
    s = np.linspace(0.0, 60.0, 300)
    truth = np.column_stack([8 * np.cos(s / 10) - 8, 5 * np.sin(s / 7), s / 10])  # a loop through the start
    start = Pose2(1.0, -2.0, 0.4)
    world_truth = compose_poses(start.as_array(), truth)
    turn = math.radians(3.0)
    c, si = math.cos(turn), math.sin(turn)
    turned = truth.copy()
    turned[:, 0], turned[:, 1] = c * truth[:, 0] - si * truth[:, 1] + 0.1, si * truth[:, 0] + c * truth[:, 1]
    assert ate(turned, world_truth, start) > 0.3
    fit = rigid_fit(turned, world_truth, start)
    assert fit.ate_m == pytest.approx(0.0, abs=1e-9)
    assert fit.rotation_rad == pytest.approx(turn, abs=1e-9)
    # the fitted frame is where the map frame sits: it carries the estimate onto the truth
    np.testing.assert_allclose(to_world(turned, fit.frame)[:, :2], world_truth[:, :2], atol=1e-9)
    noisy = turned + np.column_stack([rng.normal(0, 0.05, (len(s), 2)), np.zeros(len(s))])
    assert rigid_fit(noisy, world_truth, start).ate_m == pytest.approx(0.05 * math.sqrt(2), rel=0.15)
    mirrored = truth * np.array([1.0, -1.0, 1.0])
    assert rigid_fit(mirrored, world_truth, start).ate_m > 1.0
    assert rigid_fit(truth[:1], world_truth[:1], start).ate_m == 0.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"keyframe_distance_m": 0.0},
        {"robust_kernel": "tukey"},
        {"lost_below": 9, "relocalise_min": 4},
        {"covisibility_min_shared": 1},
        {"optimise_every": 3, "full_estimate_every": 10},
        {"odometry_sigma_floor": (0.1, 0.0, 0.1)},
    ],
)
def test_bad_slam_config_is_refused(kwargs) -> None:
    with pytest.raises(ConfigError, match="SlamConfig"):
        SlamConfig(**kwargs)


def test_perfect_mode_needs_the_truth() -> None:
    world = _featureless_room()
    slam = make_slam(world, SlamConfig(perfect=True))
    feed = LiveSensors(SensorSuite(world), make_rng(0, "sensors"))
    feed.move(world.spawn, 0.0)
    with pytest.raises(ValueError, match="true pose"):
        slam.step(0.1, world.spawn, feed)


def test_whitened_rms_tells_a_right_pose_from_a_wrong_one() -> None:
    from explorl.slam.tracking import whitened_rms

    rng = np.random.default_rng(2)
    true = np.array([0.5, 0.2, 0.1])
    lms = rng.uniform([1, -3], [6, 3], size=(30, 2))
    d = lms - true[:2]
    r = np.hypot(d[:, 0], d[:, 1])
    sr = 0.02 + 0.01 * r
    ranges = r + sr * rng.standard_normal(30)
    bearings = np.arctan2(d[:, 1], d[:, 0]) - true[2] + 0.01 * rng.standard_normal(30)
    good = whitened_rms(true, lms, ranges, bearings, 0.01, 0.02, 0.01)
    bad = whitened_rms(true + np.array([0.3, 0.0, 0.05]), lms, ranges, bearings, 0.01, 0.02, 0.01)
    assert 0.6 < good < 1.4
    assert bad > 5.0


def test_the_compiled_gates_decide_as_the_numpy_functions() -> None:
    """``gated_refinement`` (one compiled call) refines to the bits of ``refine_pose`` and accepts
    exactly when ``whitened_rms`` and ``plausible_correction`` do, over cases on both sides of each
    gate (wrong starts, outliers, tight and loose gates)."""
    from explorl.slam.tracking import (
        gated_refinement,
        plausible_correction,
        refine_pose,
        whitened_rms,
    )

    rng = np.random.default_rng(7)
    sig = (0.01, 0.02, 0.01)
    verdicts = {"rms": 0, "gate": 0, "kept": 0}
    for _ in range(300):
        m = int(rng.integers(2, 25))
        true = rng.uniform([-2, -2, -3], [2, 2, 3])
        lms = true[:2] + rng.uniform([-6, -6], [6, 6], size=(m, 2))
        d = lms - true[:2]
        r = np.hypot(d[:, 0], d[:, 1])
        ranges = r + (0.02 + 0.01 * r) * rng.standard_normal(m)
        bearings = np.arctan2(d[:, 1], d[:, 0]) - true[2] + 0.01 * rng.standard_normal(m)
        bad = rng.random(m) < rng.uniform(0, 0.5)  # outliers
        ranges[bad] += rng.uniform(0.5, 3.0, bad.sum())
        guess = true + rng.normal(0, [0.1, 0.1, 0.05]) * rng.choice([0.3, 1.0, 4.0])
        cov = np.diag(np.square(rng.uniform(0.01, 0.3, 3)))
        max_rms = float(rng.choice([1.5, 3.0, 10.0]))
        ref = refine_pose(guess, lms, ranges, bearings, *sig)
        rms_ok = whitened_rms(ref, lms, ranges, bearings, *sig) <= max_rms
        gate_ok = plausible_correction(ref - guess, cov)
        got = gated_refinement(guess, lms, ranges, bearings, sig, 1.345, max_rms, cov)
        assert (got is not None) == (rms_ok and gate_ok)
        if got is not None:
            assert got.tobytes() == ref.tobytes()
        verdicts["rms" if not rms_ok else "gate" if not gate_ok else "kept"] += 1
    assert min(verdicts.values()) >= 20, verdicts  # every outcome was exercised


@pytest.mark.parametrize("tolerance", [-0.01, float("nan")])
def test_a_bad_rebuild_tolerance_is_refused_by_name(tolerance: float) -> None:
    with pytest.raises(ConfigError, match=r"OccupancyConfig\.rebuild_tolerance_m"):
        OccupancyConfig(rebuild_tolerance_m=tolerance)
