import math

import numpy as np
import pytest

from explorl.core.config import DepthCameraConfig, LandmarkCameraConfig, LidarConfig
from explorl.core.rng import make_rng
from explorl.core.types import Pose2
from explorl.sensors.camera import LandmarkCamera, visible_bruteforce
from explorl.sensors.raycast import cast_ray, cast_ray_bruteforce
from explorl.sensors.scans import DepthCamera, Lidar
from explorl.world.generators import generate
from explorl.world.world import world_from_layout


@pytest.fixture(scope="module")
def small_world():
    return world_from_layout(generate("house", 3))


def _free_poses(world, n, seed):
    rng = make_rng(seed, "test")
    iy, ix = np.nonzero(world.clearance > 0.05)
    pick = rng.integers(0, len(ix), n)
    x, y = world.truth.cell_to_world(ix[pick], iy[pick])
    jitter = rng.uniform(-0.02, 0.02, (n, 2))
    return [
        Pose2(float(a + j[0]), float(b + j[1]), float(rng.uniform(-math.pi, math.pi)))
        for a, b, j in zip(x, y, jitter, strict=True)
    ]


def test_ray_matches_bruteforce_random(small_world):
    solid = small_world.solid
    rng = make_rng(1, "rays")
    for pose in _free_poses(small_world, 60, 2):
        gx, gy = small_world.truth.world_to_grid(pose.x, pose.y)
        for a in rng.uniform(-math.pi, math.pi, 8):
            dx, dy = math.cos(a), math.sin(a)
            fast = cast_ray(solid, float(gx), float(gy), dx, dy, 80.0)
            ref = cast_ray_bruteforce(solid, float(gx), float(gy), dx, dy, 80.0)
            assert fast == pytest.approx(ref, abs=1e-9)


def test_axis_aligned_rays_and_limits(box_grid):
    solid = box_grid.solid_mask()
    # from the cell centre (10.5, 30.5): walls at x = 1 (left wall cell 0 ends at 1) and the pillar at x = 50
    assert cast_ray(solid, 10.5, 30.5, 1.0, 0.0, 1000.0) == pytest.approx(39.5)
    assert cast_ray(solid, 10.5, 30.5, -1.0, 0.0, 1000.0) == pytest.approx(9.5)
    assert cast_ray(solid, 10.5, 30.5, 0.0, 1.0, 1000.0) == pytest.approx(28.5)
    assert cast_ray(solid, 10.5, 30.5, 1.0, 0.0, 5.0) == 5.0  # max range reached
    assert cast_ray(solid, 0.5, 0.5, 1.0, 0.0, 100.0) == 0.0  # starts inside a wall
    assert cast_ray(solid, -3.0, 0.5, 1.0, 0.0, 100.0) == 0.0  # starts outside the grid


@pytest.mark.parametrize("sensor_cls", [DepthCamera, Lidar])
def test_scans_match_bruteforce(small_world, sensor_cls):
    sensor = sensor_cls(small_world.truth, small_world.solid)
    res = small_world.truth.resolution
    for pose in _free_poses(small_world, 15, 5):
        ranges = sensor.ranges_exact(pose)
        gx, gy = small_world.truth.world_to_grid(pose.x, pose.y)
        ref = [
            cast_ray_bruteforce(
                small_world.solid,
                float(gx),
                float(gy),
                math.cos(pose.yaw + a),
                math.sin(pose.yaw + a),
                sensor.max_range_m / res,
            )
            * res
            for a in sensor.angles
        ]
        np.testing.assert_allclose(ranges, ref, atol=1e-9)
    batch = sensor.ranges_batch(np.array([p.as_array() for p in _free_poses(small_world, 5, 6)]))
    singles = np.array([sensor.ranges_exact(p) for p in _free_poses(small_world, 5, 6)])
    np.testing.assert_allclose(batch, singles, atol=1e-12)


def test_sensor_geometry_defaults():
    d = DepthCameraConfig()
    lidar = LidarConfig()
    assert d.hfov_rad == pytest.approx(math.pi / 2) and d.max_range_m == 4.0
    assert lidar.n_beams == 360 and lidar.max_range_m == 3.5


def test_scan_noise_only_on_hits(box_grid):
    lidar = Lidar(box_grid, box_grid.solid_mask(), LidarConfig(max_range_m=1.6, range_noise_m=0.05))
    scan = lidar.scan(Pose2(0.5, 0.0, 0.0), make_rng(0))
    exact = lidar.ranges_exact(Pose2(0.5, 0.0, 0.0))
    assert (~scan.hit).any() and scan.hit.any()
    assert (scan.ranges[~scan.hit] == 1.6).all()
    assert np.abs(scan.ranges[scan.hit] - exact[scan.hit]).max() > 0.0
    assert (scan.ranges <= 1.6).all()


@pytest.mark.parametrize("sensor_cls", [Lidar, DepthCamera])
def test_noisy_scans_are_numpys_element_wise_model_bit_for_bit(small_world, sensor_cls):
    # the scan's noise is applied in one compiled loop; episodes stay bit-identical only if it gives
    # numpy's element-wise result: r = exact, hit = r < max, where(hit, clip(r + s * n, 0, max), r).
    # A noise of 1 m makes the clip at 0 and at the range limit happen.
    grid, solid = small_world.truth, small_world.truth.solid_mask()
    for noise in (0.01, 1.0):
        cfg = (LidarConfig if sensor_cls is Lidar else DepthCameraConfig)(range_noise_m=noise)
        sensor = sensor_cls(grid, solid, cfg)
        clipped = 0
        for k, pose in enumerate(_free_poses(small_world, 20, 7)):
            scan = sensor.scan(pose, make_rng(k, "noise"))
            r = sensor.ranges_exact(pose)
            hit = r < sensor.max_range_m
            noisy = r + noise * make_rng(k, "noise").standard_normal(len(r))
            want = np.where(hit, np.clip(noisy, 0.0, sensor.max_range_m), r)
            np.testing.assert_array_equal(scan.hit, hit)
            assert scan.ranges.tobytes() == want.tobytes()
            clipped += int(np.count_nonzero(hit & ((noisy < 0.0) | (noisy > sensor.max_range_m))))
        assert noise < 1.0 or clipped > 0
    noiseless = sensor.scan(pose)
    assert noiseless.ranges.tobytes() == sensor.ranges_exact(pose).tobytes()


def test_landmark_camera_matches_bruteforce(small_world):
    cfg = LandmarkCameraConfig()
    cam = LandmarkCamera(small_world.truth, small_world.solid, small_world.landmarks.xy, cfg)
    total = 0
    for pose in _free_poses(small_world, 25, 9):
        fast = cam.visible(pose)
        ref = visible_bruteforce(small_world.truth, small_world.solid, small_world.landmarks.xy, pose, cfg)
        np.testing.assert_array_equal(np.sort(fast), ref)
        total += len(fast)
        # every visible landmark is within the frustum
        d = small_world.landmarks.xy[fast] - [pose.x, pose.y]
        depth = d @ [math.cos(pose.yaw), math.sin(pose.yaw)]
        assert ((depth > 0) & (depth <= cfg.detection_range_m)).all()
    assert total > 50


def test_motion_blur_drops_detections(small_world):
    cam = LandmarkCamera(small_world.truth, small_world.solid, small_world.landmarks.xy)
    pose = max(_free_poses(small_world, 40, 11), key=lambda p: len(cam.visible(p)))
    n_vis = len(cam.visible(pose))
    still = np.mean([len(cam.observe(pose, 0.0, make_rng(s))) for s in range(30)])
    fast = np.mean([len(cam.observe(pose, 0.6, make_rng(s))) for s in range(30)])
    blurred = np.mean([len(cam.observe(pose, 0.9, make_rng(s))) for s in range(30)])
    assert still == pytest.approx(0.95 * n_vis, rel=0.1)
    assert fast < 0.6 * still
    assert blurred == 0
    cfg = cam.config
    assert cfg.detection_probability(0.0) == cfg.detection_prob
    assert cfg.detection_probability(0.5) < cfg.detection_prob


def test_observation_noise_statistics(small_world):
    cfg = LandmarkCameraConfig(detection_prob=1.0)
    cam = LandmarkCamera(small_world.truth, small_world.solid, small_world.landmarks.xy, cfg)
    pose = max(_free_poses(small_world, 40, 12), key=lambda p: len(cam.visible(p)))
    errs = []
    for s in range(50):
        obs = cam.observe(pose, 0.0, make_rng(s))
        d = small_world.landmarks.xy[obs.ids] - [pose.x, pose.y]
        true_b = np.arctan2(d[:, 1], d[:, 0]) - pose.yaw
        errs.append(np.angle(np.exp(1j * (obs.bearings - true_b))))
    errs = np.concatenate(errs)
    assert np.std(errs) == pytest.approx(cfg.bearing_noise_rad, rel=0.15)


def test_observations_are_numpys_element_wise_measurement_model_bit_for_bit(small_world):
    """The camera measures in one compiled loop; the same bits as the numpy formula it replaced (so
    episodes did not change): range = max(r + (s0 + s1 r) n0, 0), bearing = atan2 + (sb n1 - yaw + pi)
    wrapped to [-pi, pi)."""
    cfg = LandmarkCameraConfig()
    cam = LandmarkCamera(small_world.truth, small_world.solid, small_world.landmarks.xy, cfg)
    n = 0
    for k, pose in enumerate(_free_poses(small_world, 25, 13)):
        obs = cam.observe(pose, 0.1, make_rng(k))
        rng = make_rng(k)
        idx = cam.visible(pose)
        idx = idx[rng.random(idx.size) < cfg.detection_probability(0.1)]
        noise = rng.standard_normal((2, idx.size))
        d = small_world.landmarks.xy[idx] - [pose.x, pose.y]
        r = np.hypot(d[:, 0], d[:, 1])
        ranges = np.maximum(r + (cfg.range_noise_m + cfg.range_noise_per_m * r) * noise[0], 0.0)
        bearings = np.arctan2(d[:, 1], d[:, 0]) + (cfg.bearing_noise_rad * noise[1] - pose.yaw + math.pi)
        np.testing.assert_array_equal(obs.ids, idx)
        np.testing.assert_array_equal(obs.ranges, ranges)
        np.testing.assert_array_equal(obs.bearings, bearings % (2 * math.pi) - math.pi)
        n += len(idx)
    assert n > 50


@pytest.mark.parametrize("hfov_deg", [90.0, 170.0, 20.0])
def test_the_bucketed_camera_query_equals_the_scan_of_every_landmark(hfov_deg: float) -> None:
    """The camera reads only the landmark buckets that meet its view's bounding box: the same indices,
    in the same order, as :func:`points_in_view` over every landmark of the world (a 40 m x 32 m
    office, ~4,000 landmarks), for the default, a very wide and a narrow field of view."""
    from explorl.core.config import LandmarkCameraConfig
    from explorl.sensors.raycast import points_in_view
    from explorl.world.registry import load_world

    world = load_world("office:2@40x32", seed=0)
    cfg = LandmarkCameraConfig(hfov_rad=math.radians(hfov_deg))
    cam = LandmarkCamera(world.truth, world.solid, world.landmarks.xy, cfg)
    assert len(world.landmarks.xy) > 2000 and cam._nbx * cam._nby > 20
    buf = np.empty(len(world.landmarks.xy), dtype=np.int64)
    seen = 0
    for pose in _free_poses(world, 60, 4):
        gx, gy = world.truth.grid_point(pose.x, pose.y)
        for occlusion in (False, True):
            n = points_in_view(world.solid, cam._gxy, gx, gy, math.cos(pose.yaw), math.sin(pose.yaw),
                               cam.config.detection_range_m / world.truth.resolution, cam._tan_half,
                               occlusion, 0.0, buf)  # fmt: skip
            got = cam.visible(pose) if occlusion else cam.in_frustum(pose)
            np.testing.assert_array_equal(got, buf[:n])
            seen += n
    assert seen > 500
