"""The plant: the robot, its odometry, sensors and SLAM, stepped together.

Used by the exploration episode (and through it the Gymnasium env) and by ``explorl ros sim``: the one
place that sets them up from an :class:`EpisodeConfig`. The lidar is read into map-frame obstacle
points at ``lidar_interval_s`` and kept in an obstacle layer (``NavigationConfig.obstacle_layer``);
stuck contacts are kept as a bumper layer.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from explorl.core.rng import make_rng
from explorl.core.types import Pose2
from explorl.navigation.obstacle_layer import ObstacleLayer
from explorl.robot.kinematics import DiffDriveRobot, RobotState
from explorl.robot.odometry import Odometry
from explorl.sensors.scans import Scan
from explorl.sensors.suite import SensorSuite
from explorl.sim.drive import LiveSensors
from explorl.sim.episode_config import EpisodeConfig
from explorl.sim.slam_drive import make_slam
from explorl.slam.system import Slam, TrackingState
from explorl.world.world import World

STEP_KINDS = ("keyframe", "lidar", "tracked frame", "odometry only")
"""what a :meth:`Plant.step` did, the first that holds: made a SLAM keyframe, read the lidar, tracked a
camera frame, or only integrated the odometry (``bench profile``'s table by kind of step)"""


class Plant:
    """One simulated robot in ``world``; :meth:`step` advances ``config.sim.dt_s``."""

    def __init__(self, config: EpisodeConfig, world: World) -> None:
        cfg = config
        self.config, self.world = cfg, world
        self.suite = SensorSuite(world, cfg.sensors)
        self.robot = DiffDriveRobot(cfg.robot, world.clearance_at, world.spawn, world=world)
        self.odom = Odometry(cfg.odometry, world.spawn, make_rng(cfg.seed, "odometry"))
        self.feed = LiveSensors(self.suite, make_rng(cfg.seed, "sensors"))
        slam_cfg = (
            cfg.slam if cfg.slam.perfect == cfg.perfect_slam else replace(cfg.slam, perfect=cfg.perfect_slam)
        )
        self.slam: Slam = make_slam(world, slam_cfg, odometry=cfg.odometry, sensors=cfg.sensors)
        self.slam.start(self.odom.pose, world.spawn)
        self.t = 0.0
        self.k = 0
        self.turn_in_place_steps = 0
        """steps in which the robot turned without translating"""
        self.state: RobotState = self.robot.state
        self.lidar_xy = np.zeros((0, 2))
        self.last_scan: Scan | None = None
        """the last lidar scan read (for recordings)"""
        self.contacts: list[tuple[float, float]] = []
        occ = self.slam.occupancy
        self.layer: ObstacleLayer | None = (
            ObstacleLayer(occ.resolution, (occ.origin[0], occ.origin[1], 0.0), occ.width, occ.height)
            if cfg.navigation.obstacle_layer
            else None
        )
        """what the lidar saw, kept until a beam passes through it (None: the latest scan only)"""
        self._last_lidar_t = -math.inf
        self.timers: dict[str, float] = {}
        self.step_kinds: dict[str, list[float]] = {kind: [0, 0.0] for kind in STEP_KINDS}
        """per kind of step (:data:`STEP_KINDS`): [steps, wall time of :meth:`step` in seconds]"""

    # -- what the robot knows -----------------------------------------------------------------------
    @property
    def pose(self) -> Pose2:
        """The SLAM estimate (map frame)."""
        return self.slam.pose

    @property
    def tracking(self) -> TrackingState:
        return self.slam.state

    def obstacles(self) -> np.ndarray:
        """The costmap's obstacle points (map frame): the latest lidar hits, the obstacle layer's marks
        on cells the SLAM map does not hold free, and the bumper contacts."""
        parts = [self.lidar_xy]
        if self.layer is not None:
            parts.append(self.layer.points(unless_free=self.slam.occupancy.to_gridmap()))
        if self.contacts:
            parts.append(np.array(self.contacts).reshape(-1, 2))
        return np.vstack(parts) if len(parts) > 1 else self.lidar_xy

    def clearing_obstacles(self) -> np.ndarray:
        """What the costmap holds after move_base's clearing recovery (:meth:`clear_costmaps`): the
        latest scan, and beyond its reach the layer's marks (on cells the map does not hold free); no
        contacts."""
        if self.layer is None:
            return self.lidar_xy
        p = self.slam.pose
        reach = self.config.sensors.lidar.max_range_m
        far = self.layer.points_beyond(p.x, p.y, reach, unless_free=self.slam.occupancy.to_gridmap())
        return np.vstack([self.lidar_xy, far]) if len(far) else self.lidar_xy

    def clear_costmaps(self) -> None:
        """The bumper layer emptied and, within the lidar's reach, the obstacle layer replaced by the
        latest scan: the costmap becomes :meth:`clearing_obstacles` (a robot boxed in by hits on a
        doorway's jambs, or by a contact, gets out)."""
        self.contacts.clear()
        if self.layer is not None:
            p = self.slam.pose
            self.layer.clear_within(p.x, p.y, self.config.sensors.lidar.max_range_m)
            if len(self.lidar_xy):
                self.layer.update(p.x, p.y, self.lidar_xy, np.ones(len(self.lidar_xy), dtype=np.bool_))

    def add_contact(self) -> None:
        """What the robot ran into becomes an obstacle for every later plan (the bumper layer)."""
        p = self.slam.pose
        reach = self.config.robot.radius_m + 0.05
        self.contacts.append((p.x + reach * math.cos(p.yaw), p.y + reach * math.sin(p.yaw)))

    def add_time(self, key: str, dt: float) -> None:
        """Add ``dt`` of wall time to the stage ``key`` (the episode's ``wall_breakdown``)."""
        self.timers[key] = self.timers.get(key, 0.0) + dt

    def reseed_noise(self, seed: int) -> None:
        """Draw the sensor and odometry noise from here on from ``seed`` (the same streams
        :func:`~explorl.core.rng.make_rng` names for an episode of that seed): the same state, another
        future of the noise."""
        self.feed.rng = make_rng(seed, "sensors")
        self.odom.rng = make_rng(seed, "odometry")

    # -- time ---------------------------------------------------------------------------------------
    def step(self, v: float, w: float) -> bool:
        """Drive with (v, w) for one step; True when the lidar was read (every ``lidar_interval_s``)."""
        t0 = time.perf_counter()
        self.state = self.robot.step(v, w, self.config.sim.dt_s)
        if self.state.v == 0.0 and self.state.w != 0.0:
            self.turn_in_place_steps += 1
        o = self.odom.update(self.state.pose)
        self.k += 1
        self.t = self.k * self.config.sim.dt_s
        self.feed.move(self.state.pose, self.state.w)
        t1 = time.perf_counter()
        self.add_time("robot", t1 - t0)
        keyframe = self.slam.step(self.t, o, self.feed, truth=self.state.pose)
        t2 = time.perf_counter()
        self.add_time("slam", t2 - t1)
        if self.t - self._last_lidar_t < self.config.navigation.lidar_interval_s - 1e-9:
            tracked = self.feed.last_observation is not None  # the SLAM read this step's camera frame
            kind = "keyframe" if keyframe else "tracked frame" if tracked else "odometry only"
            self._count_step(kind, t2 - t0)
            return False
        scan = self.feed.lidar_scan()
        self.last_scan = scan
        p = self.slam.pose
        ends = scan.endpoints(p)
        self.lidar_xy = ends[scan.hit]
        if self.layer is not None:
            self.layer.update(p.x, p.y, ends, scan.hit)
        self._last_lidar_t = self.t
        t3 = time.perf_counter()
        self.add_time("lidar", t3 - t2)
        self._count_step("keyframe" if keyframe else "lidar", t3 - t0)
        return True

    def _count_step(self, kind: str, dt: float) -> None:
        row = self.step_kinds[kind]
        row[0] += 1
        row[1] += dt
