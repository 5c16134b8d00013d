"""A scripted drive: follow a fixed route of waypoints with the real limits, sensing every step.

Used by ``make demo`` and as the fixed route of the SLAM checks. The controller turns towards the
next waypoint (in place when the heading error is large), then drives with a proportional heading
correction; it never exceeds the robot's speed and acceleration limits (the robot enforces them).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from explorl.core.config import OdometryNoiseConfig, RobotConfig, SensorsConfig, SimConfig
from explorl.core.rng import make_rng
from explorl.core.types import Pose2, wrap_angle
from explorl.robot.kinematics import DiffDriveRobot
from explorl.robot.odometry import Odometry
from explorl.sensors.camera import LandmarkObservation
from explorl.sensors.scans import Scan
from explorl.sensors.suite import SensorSuite
from explorl.slam.system import Slam
from explorl.world.world import World


def waypoint_command(pose: Pose2, target: tuple[float, float], cfg: RobotConfig) -> tuple[float, float]:
    """(v, w) towards ``target``: turn in place above 0.35 rad heading error, else drive and steer."""
    err = wrap_angle(math.atan2(target[1] - pose.y, target[0] - pose.x) - pose.yaw)
    w = max(-cfg.max_angular_speed_rps, min(cfg.max_angular_speed_rps, 1.5 * err))
    if abs(err) > 0.35:
        return 0.0, w
    dist = math.hypot(target[0] - pose.x, target[1] - pose.y)
    v = min(cfg.max_linear_speed_mps, 0.8 * dist + 0.05) * math.cos(err)
    return v, w


class LiveSensors:
    """The robot's sensors at its current true pose, each read at most once per step and only on demand.

    This is the :class:`explorl.slam.SensorFeed` the simulator hands the SLAM, so perfect-localisation
    runs skip the per-step camera work.
    """

    def __init__(self, suite: SensorSuite, rng: np.random.Generator):
        self.suite = suite
        self.rng = rng
        self.pose = Pose2(0.0, 0.0, 0.0)
        self.w = 0.0
        self.last_observation: LandmarkObservation | None = None
        self.last_depth: Scan | None = None
        self.last_lidar: Scan | None = None

    def move(self, pose: Pose2, w: float) -> None:
        self.pose, self.w = pose, w
        self.last_observation = self.last_depth = self.last_lidar = None

    def observe(self) -> LandmarkObservation:
        if self.last_observation is None:
            self.last_observation = self.suite.camera.observe(self.pose, self.w, self.rng)
        return self.last_observation

    def depth_scan(self) -> Scan:
        if self.last_depth is None:
            self.last_depth = self.suite.depth.scan(self.pose, self.rng)
        return self.last_depth

    def lidar_scan(self) -> Scan:
        if self.last_lidar is None:
            self.last_lidar = self.suite.lidar.scan(self.pose, self.rng)
        return self.last_lidar


@dataclass
class StepRecord:
    t: float
    true_pose: Pose2
    odom_pose: Pose2
    w: float
    observation: LandmarkObservation | None
    """None when a SLAM in perfect mode did not need the camera this step"""
    depth: Scan | None = None
    lidar: Scan | None = None


@dataclass
class DriveResult:
    times: np.ndarray
    true_poses: np.ndarray
    """[N, 3] ground-truth poses"""
    odom_poses: np.ndarray
    """[N, 3] odometry poses"""
    landmarks_seen: np.ndarray
    """[N] landmarks detected per step"""
    collisions: int
    distance_m: float
    waypoints_reached: int
    finished: bool
    steps: list[StepRecord] = field(default_factory=list)


def scripted_drive(
    world: World,
    route: tuple[tuple[float, float], ...] | list[tuple[float, float]] | None = None,
    *,
    seed: int = 0,
    duration_s: float = 600.0,
    robot_config: RobotConfig | None = None,
    sensors_config: SensorsConfig | None = None,
    odometry_config: OdometryNoiseConfig | None = None,
    sim_config: SimConfig | None = None,
    waypoint_tolerance_m: float = 0.15,
    keep_steps: bool = False,
    scan_every: int = 1,
    on_step: Callable[[StepRecord], None] | None = None,
    slam: Slam | None = None,
    repeat_route: bool = False,
) -> DriveResult:
    """Drive ``route`` (default: the layout's route) until its end or ``duration_s`` [sim s].

    With ``slam``, every step is passed to it and the camera is read only when the SLAM asks (plus
    ``scan_every`` scans for the records). ``repeat_route`` starts the route again at its end, so a
    fixed duration can be driven on a closed route.
    """
    rcfg = robot_config or RobotConfig()
    sim = sim_config or SimConfig()
    route = list(route if route is not None else (world.layout.route if world.layout else ()))
    if not route:
        raise ValueError(f"{world.name}: no route to drive (give one or use a world with a scripted route)")
    sensors = SensorSuite(world, sensors_config)
    robot = DiffDriveRobot(rcfg, world.clearance_at, world.spawn, world=world)
    odom = Odometry(odometry_config or OdometryNoiseConfig(), world.spawn, make_rng(seed, "odometry"))
    feed = LiveSensors(sensors, make_rng(seed, "sensors"))
    n_max = round(duration_s / sim.dt_s)
    if slam is not None:
        slam.start(odom.pose, world.spawn)
    times, true_p, odom_p, seen = [], [], [], []
    steps: list[StepRecord] = []
    collisions = 0
    laps = 0
    wp = (
        1
        if len(route) > 1 and math.hypot(route[0][0] - world.spawn.x, route[0][1] - world.spawn.y) < 0.2
        else 0
    )
    for k in range(n_max):
        pose = robot.pose
        while (
            wp < len(route)
            and math.hypot(route[wp][0] - pose.x, route[wp][1] - pose.y) < waypoint_tolerance_m
        ):
            wp += 1
        if wp >= len(route) and repeat_route and len(route) > 1:
            wp = 0
            laps += 1
            continue
        if wp >= len(route):
            break
        v_cmd, w_cmd = waypoint_command(pose, route[wp], rcfg)
        state = robot.step(v_cmd, w_cmd, sim.dt_s)
        collisions += int(state.collided)
        o = odom.update(state.pose)
        t = (k + 1) * sim.dt_s
        feed.move(state.pose, state.w)
        if slam is None:
            obs: LandmarkObservation | None = feed.observe()
        else:
            slam.step(t, o, feed, truth=state.pose)
            obs = feed.last_observation
        rec = StepRecord(t, state.pose, o, state.w, obs)
        if scan_every and (k % scan_every == 0):
            rec.depth = feed.depth_scan()
            rec.lidar = feed.lidar_scan()
        times.append(rec.t)
        true_p.append(state.pose.as_array())
        odom_p.append(o.as_array())
        seen.append(len(obs) if obs is not None else 0)
        if keep_steps:
            steps.append(rec)
        if on_step is not None:
            on_step(rec)
    return DriveResult(
        times=np.array(times),
        true_poses=np.array(true_p).reshape(-1, 3),
        odom_poses=np.array(odom_p).reshape(-1, 3),
        landmarks_seen=np.array(seen, dtype=np.int64),
        collisions=collisions,
        distance_m=robot.state.odometer_m,
        waypoints_reached=laps * len(route) + min(wp, len(route)),
        finished=wp >= len(route),
        steps=steps,
    )
