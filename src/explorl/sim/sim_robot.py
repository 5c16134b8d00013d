"""The simulated robot behind ``explorl ros sim``: the episode's :class:`~explorl.sim.plant.Plant` and
a move_base-like goal service on the episode's :class:`~explorl.cycle.executor.GoalExecutor` (plan,
follow, replan, blocked / stuck / no progress).

No ROS here: the node publishes what this class exposes (map, odometry, scan, poses) and maps its
goal status onto the action server.
"""

from __future__ import annotations

import math

import numpy as np

from explorl.core.types import Pose2
from explorl.cycle.executor import GoalExecutor, Outcome
from explorl.navigation.costmap import build_costmap
from explorl.navigation.planner import Planner
from explorl.sensors.scans import Scan
from explorl.sim.episode_config import EpisodeConfig
from explorl.sim.plant import Plant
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
        self.plant = Plant(config, self.world)
        self.slam = self.plant.slam
        self.executor = GoalExecutor(config.navigation, config.robot, config.follower, config.costmap)
        self._spawn_inv = self.world.spawn.inverse()
        self.goal_state = "idle"
        self.goal: np.ndarray | None = None
        self.last_outcome: Outcome | None = None
        self.abort_goals = abort_goals
        """abort this many goals at once (to exercise a client's retry policy)"""
        self.goals_received = 0

    # -- state --------------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.plant.t

    @property
    def map_pose(self) -> Pose2:
        return self.slam.pose

    @property
    def odom_pose(self) -> Pose2:
        return self._spawn_inv.compose(self.plant.odom.pose)

    @property
    def true_pose(self) -> Pose2:
        return self.plant.robot.pose

    @property
    def velocity(self) -> tuple[float, float]:
        return self.plant.robot.state.v, self.plant.robot.state.w

    def occupancy(self) -> GridMap:
        return self.slam.occupancy.to_gridmap()

    def scan(self) -> Scan:
        return self.plant.feed.lidar_scan()

    # -- goals --------------------------------------------------------------------------------------
    def set_goal(self, x: float, y: float, yaw: float | None = None) -> bool:
        """Plan to (x, y) in the map frame, turning to ``yaw`` on arrival (move_base's goal
        orientation, to the executor's yaw tolerance); False (and state 'aborted') when there is no
        path."""
        self.goals_received += 1
        self.goal = np.array([x, y], float)
        self.executor.stop()
        if self.goals_received <= self.abort_goals:
            self.goal_state = "aborted"
            return False
        est = self.map_pose
        planner = Planner(
            build_costmap(self.occupancy(), self.plant.obstacles(), self.config.costmap),
            escape_m=self.config.navigation.escape_m,
        )
        path = planner.plan((est.x, est.y), (x, y))
        if path is None:
            self.goal_state = "aborted"
            return False
        look = None if yaw is None else np.array([x + math.cos(yaw), y + math.sin(yaw)])
        self.executor.start(path, est, self.t, look)
        self.goal_state = "active"
        return True

    def cancel(self) -> None:
        if self.goal_state == "active":
            self.goal_state = "cancelled"
        self.executor.stop()

    # -- time ---------------------------------------------------------------------------------------
    def step(self) -> None:
        v, w = 0.0, 0.0
        if self.slam.state is TrackingState.NOT_INITIALISED:
            w = 0.3
        elif self.executor.active:
            cmd = self.executor.command(self.map_pose)
            if isinstance(cmd, Outcome):  # reached
                self.goal_state, self.last_outcome = "reached", Outcome.REACHED
            else:
                v, w = cmd
        lidar_read = self.plant.step(v, w)
        if lidar_read and self.executor.active:
            p = self.plant
            out = self.executor.check(
                p.t, self.map_pose, self.occupancy(), p.lidar_xy, p.obstacles, p.state.collided
            )
            if out is not None:
                self.goal_state, self.last_outcome = "aborted", out
                if out is Outcome.STUCK:
                    p.add_contact()
