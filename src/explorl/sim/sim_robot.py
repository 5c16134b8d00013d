"""The simulated robot behind ``explorl ros sim``: world, robot, odometry, sensors and SLAM stepped
together, and a move_base-like goal service that plans and drives with explorl's planner.

No ROS here: the node publishes what this class exposes (map, odometry, scan, poses) and maps its
goal status onto the action server.
"""

from __future__ import annotations

import math

import numpy as np

from explorl.core.rng import make_rng
from explorl.core.types import Pose2
from explorl.navigation.costmap import build_costmap
from explorl.navigation.follower import PathFollower
from explorl.navigation.planner import Planner
from explorl.robot.kinematics import DiffDriveRobot
from explorl.robot.odometry import Odometry
from explorl.sensors.scans import Scan
from explorl.sensors.suite import SensorSuite
from explorl.sim.drive import LiveSensors
from explorl.sim.episode_config import EpisodeConfig
from explorl.sim.slam_drive import make_slam
from explorl.slam.system import TrackingState
from explorl.world.gridmap import GridMap
from explorl.world.registry import load_world
from explorl.world.world import World

GOAL_STATES = ("idle", "active", "reached", "aborted", "cancelled")


class SimRobot:
    """One simulated robot; :meth:`step` advances ``config.sim.dt_s``.

    Frames: ``map`` is the SLAM map frame (the start pose), ``odom`` coincides with it at the start
    and drifts with the odometry; :attr:`map_pose` is the SLAM estimate, :attr:`odom_pose` the
    odometry in the odom frame, :attr:`true_pose` the ground truth (world frame, for evaluation).
    """

    def __init__(self, config: EpisodeConfig, world: World | None = None, abort_goals: int = 0):
        self.config = config
        self.world = world or load_world(config.world, seed=config.seed)
        cfg = config
        self.suite = SensorSuite(self.world, cfg.sensors)
        self.robot = DiffDriveRobot(cfg.robot, self.world.clearance_at, self.world.spawn)
        self.odom = Odometry(cfg.odometry, self.world.spawn, make_rng(cfg.seed, "odometry"))
        self.feed = LiveSensors(self.suite, make_rng(cfg.seed, "sensors"))
        slam_cfg = cfg.slam
        if slam_cfg.perfect != cfg.perfect_slam:
            from dataclasses import replace

            slam_cfg = replace(slam_cfg, perfect=cfg.perfect_slam)
        self.slam = make_slam(self.world, slam_cfg, odometry=cfg.odometry, sensors=cfg.sensors)
        self.slam.start(self.odom.pose, self.world.spawn)
        self._spawn_inv = self.world.spawn.inverse()
        self.t = 0.0
        self.goal_state = "idle"
        self.goal: np.ndarray | None = None
        self.follower: PathFollower | None = None
        self._progress = (math.inf, 0.0)
        self._last_replan = 0.0
        self.abort_goals = abort_goals
        """abort this many goals at once (to exercise a client's retry policy)"""
        self.goals_received = 0

    # -- state --------------------------------------------------------------------------------------
    @property
    def map_pose(self) -> Pose2:
        return self.slam.pose

    @property
    def odom_pose(self) -> Pose2:
        return self._spawn_inv.compose(self.odom.pose)

    @property
    def true_pose(self) -> Pose2:
        return self.robot.pose

    @property
    def velocity(self) -> tuple[float, float]:
        return self.robot.state.v, self.robot.state.w

    def occupancy(self) -> GridMap:
        return self.slam.occupancy.to_gridmap()

    def scan(self) -> Scan:
        return self.feed.lidar_scan()

    # -- goals --------------------------------------------------------------------------------------
    def set_goal(self, x: float, y: float) -> bool:
        """Plan to (x, y) in the map frame; False (and state 'aborted') when there is no path."""
        self.goals_received += 1
        self.goal = np.array([x, y], float)
        if self.goals_received <= self.abort_goals:
            self.follower, self.goal_state = None, "aborted"
            return False
        path = self._plan()
        if path is None:
            self.follower, self.goal_state = None, "aborted"
            return False
        self.follower = PathFollower(path, self.config.robot, self.config.follower)
        self.goal_state = "active"
        self._progress = (self.follower.remaining_m(), self.t)
        self._last_replan = self.t
        return True

    def cancel(self) -> None:
        if self.goal_state == "active":
            self.goal_state = "cancelled"
        self.follower = None

    def _plan(self) -> np.ndarray | None:
        assert self.goal is not None
        scan = self.scan()
        est = self.map_pose
        a = est.yaw + scan.angles[scan.hit]
        r = scan.ranges[scan.hit]
        obs = np.column_stack([est.x + r * np.cos(a), est.y + r * np.sin(a)])
        planner = Planner(build_costmap(self.occupancy(), obs, self.config.costmap))
        return planner.plan((est.x, est.y), (float(self.goal[0]), float(self.goal[1])))

    # -- time ---------------------------------------------------------------------------------------
    def step(self) -> None:
        cfg = self.config
        nav = cfg.navigation
        dt = cfg.sim.dt_s
        v, w = 0.0, 0.0
        if self.slam.state is TrackingState.NOT_INITIALISED:
            w = 0.3
        elif self.follower is not None:
            pose = self.map_pose
            if self.follower.reached(pose):
                self.follower, self.goal_state = None, "reached"
            else:
                v, w = self.follower.command(pose)
                rem = self.follower.remaining_m()
                if rem < self._progress[0] - nav.progress_m:
                    self._progress = (rem, self.t)
                if self.t - self._last_replan >= nav.replan_period_s:
                    self._last_replan = self.t
                    path = self._plan()
                    if path is None:
                        self.follower, self.goal_state = None, "aborted"
                        v, w = 0.0, 0.0
                    else:
                        self.follower = PathFollower(path, cfg.robot, cfg.follower)
                if self.follower is not None and self.t - self._progress[1] >= nav.progress_timeout_s:
                    self.follower, self.goal_state = None, "aborted"
                    v, w = 0.0, 0.0
        state = self.robot.step(v, w, dt)
        o = self.odom.update(state.pose)
        self.t += dt
        self.feed.move(state.pose, state.w)
        self.slam.step(self.t, o, self.feed, truth=state.pose)
