"""Driving to one goal: follow the path, replan, and give up with a reason.

:class:`GoalExecutor` is move_base for the simulator (the episode and ``explorl ros sim``'s action
server): it follows the planned path, replans every ``replan_period_s`` or when the lidar blocks the
next stretch, and ends the goal with one :class:`Outcome`: reached, no path, stuck (continuous contact
for ``stuck_timeout_s``) or no progress (the remaining path has not shrunk by ``progress_m`` for
``progress_timeout_s``, explore_lite's timeout).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from explorl.core.config import RobotConfig
from explorl.core.errors import ConfigError
from explorl.core.types import Pose2
from explorl.navigation.costmap import CostmapConfig, build_costmap, window_margin_m
from explorl.navigation.follower import FollowerConfig, PathFollower
from explorl.navigation.planner import Planner, plan_boxed
from explorl.world.gridmap import GridMap, known_window


class Outcome(StrEnum):
    """How a goal ended."""

    REACHED = "reached"
    NO_PATH = "no_path"
    STUCK = "stuck"
    NO_PROGRESS = "no_progress"
    TIMEOUT = "timeout"
    """no result from an external executor (move_base) in time"""
    ABORTED = "aborted"
    """an external executor gave up without saying why"""
    CANCELLED = "cancelled"
    """taken away by the SLAM-lost recovery"""
    SEEN = "seen"
    """the goal's frontier was mapped before the robot got there (``PolicyConfig.end_when_seen``)"""
    REPLACED = "replaced"
    """a fixed-rate re-decision sent another goal"""
    UNFINISHED = "unfinished"
    """still active when the episode ended"""

    @property
    def failed(self) -> bool:
        """Whether the goal was given up (counts towards the retry and blacklist rules)."""
        return self in (Outcome.NO_PATH, Outcome.STUCK, Outcome.NO_PROGRESS, Outcome.TIMEOUT, Outcome.ABORTED)


@dataclass(frozen=True)
class NavigationConfig:
    lidar_interval_s: float = 0.5
    """the lidar feeds the costmap and the blocked-path check this often [s]"""
    obstacle_layer: bool = True
    """the lidar's hits stay in the costmap until a later beam passes through them (costmap_2d's
    obstacle layer, as in the original's move_base; :mod:`explorl.navigation.obstacle_layer`); False:
    the costmap holds the latest scan only (explorl before 2026-12-18)"""
    replan_period_s: float = 10.0
    """the path to the goal is replanned on the current map this often [s]"""
    progress_timeout_s: float = 30.0
    """abort when the remaining path has not shrunk by ``progress_m`` for this long [s] (explore_lite)"""
    progress_m: float = 0.25
    stuck_timeout_s: float = 3.0
    """abort after this long in continuous contact [s]"""
    recovery_turn_s: float = 3.0
    """after a stuck abort, turn in place this long before the next decision [s]"""
    block_clearance_m: float = 0.2
    """a lidar hit this close to the next 1.5 m of path blocks it [m]"""
    recovery_turn_rate_rps: float = 0.3
    """turn rate in place: the SLAM-lost recovery and the turn to face a frontier on arrival (below the
    camera's 0.35 rad/s blur onset) [rad/s]"""
    goal_yaw_tolerance_rad: float = 0.26
    """on arrival the robot turns to face what it came to see (the frontier's centroid) to within this
    (the original's move_base yaw tolerance) [rad]; a goal reached from afar or with the frontier
    behind the camera would otherwise count as visited with the frontier unseen"""
    goal_tolerance_m: float = 0.5
    """when a replan finds no path because the goal's own cell became inscribed or lethal (a wall or a
    lidar return mapped next to the frontier it was sent to), the goal moves to the nearest reachable
    cell within this of it (navfn's ``default_tolerance``); 0: such a goal is given up (``no_path``,
    explorl before 2026-12-23) [m]"""
    escape_m: float = 0.3
    """the planner may cross inscribed cells this close to the robot, outward only [m]"""
    clearing_escape_m: float = 0.6
    """... and this close when every candidate was unreachable (after clearing the bumper layer) [m]"""
    recovery_grace_m: float = 1.5
    """no new recovery until the robot has driven this far since the last one [m]: a goal beyond a blank
    wall would otherwise loop (turn to it, get lost, turn back, relocalise, turn to it...)"""
    recovery_keyframe_radius_m: float = 2.0
    """the recovery drives to the keyframe within this distance that observed the most landmarks [m]"""
    recovery_timeout_s: float = 30.0
    """the recovery's drive to the keyframe ends after this long [s]"""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.goal_tolerance_m) and self.goal_tolerance_m >= 0):
            got = self.goal_tolerance_m
            raise ConfigError(f"NavigationConfig.goal_tolerance_m: must be a number >= 0, got {got}")


BOX_GROWTH = (0.5, 2.0)
"""a replan's boxes (:func:`~explorl.navigation.planner.plan_boxed`), each margin this times the
robot's distance to the goal, tried in turn before the whole known map; a box whose path cost more
than it could show is followed by one with the margin it asks for instead"""


class GoalExecutor:
    """Follows one goal at a time; :meth:`command` every step, :meth:`check` at the lidar rate."""

    def __init__(
        self,
        nav: NavigationConfig,
        robot: RobotConfig,
        follower: FollowerConfig,
        costmap: CostmapConfig,
    ) -> None:
        self.nav, self.robot, self.follower_cfg, self.costmap_cfg = nav, robot, follower, costmap
        self.follower: PathFollower | None = None
        self.sent_from: Pose2 | None = None
        self._best_remaining = math.inf
        self._progress_t = 0.0
        self._replan_t = 0.0
        self._stuck_since: float | None = None
        self.look_at: np.ndarray | None = None
        self._arrived = False
        self._goal_costmap = costmap
        self._map_only = False

    @property
    def active(self) -> bool:
        return self.follower is not None

    @property
    def goal(self) -> np.ndarray | None:
        return None if self.follower is None else self.follower.goal

    @property
    def path(self) -> np.ndarray | None:
        return None if self.follower is None else self.follower.path

    def start(
        self,
        path: np.ndarray,
        pose: Pose2,
        t: float,
        look_at: np.ndarray | None = None,
        costmap: CostmapConfig | None = None,
        map_only: bool = False,
    ) -> None:
        """Follow ``path``; on arrival turn to face ``look_at`` (map frame), if given. Replans use
        ``costmap`` (the config the goal was found on) when given, else the executor's own, and the
        map alone when ``map_only`` (the goal was found without the lidar layer)."""
        self.follower = PathFollower(path, self.robot, self.follower_cfg)
        self._goal_costmap = costmap or self.costmap_cfg
        self._map_only = map_only
        self.look_at = None if look_at is None else np.asarray(look_at, float).copy()
        self._arrived = False
        self.sent_from = pose
        self._best_remaining, self._progress_t, self._replan_t = self.follower.remaining_m(), t, t
        self._stuck_since = None

    def stop(self) -> None:
        self.follower = None

    def command(self, pose: Pose2) -> tuple[float, float] | Outcome:
        """The velocity command toward the goal, or ``Outcome.REACHED`` (the goal is then cleared)."""
        assert self.follower is not None
        if self._arrived or self.follower.reached(pose):
            self._arrived = True
            turn = self._turn_to_look(pose)
            if turn is not None:
                return 0.0, turn
            self.follower = None
            return Outcome.REACHED
        return self.follower.command(pose)

    def _turn_to_look(self, pose: Pose2) -> float | None:
        """The turn rate toward ``look_at``, or None when facing it (or standing on it)."""
        if self.look_at is None:
            return None
        dx, dy = float(self.look_at[0]) - pose.x, float(self.look_at[1]) - pose.y
        if math.hypot(dx, dy) < 0.1:
            return None
        err = math.remainder(math.atan2(dy, dx) - pose.yaw, math.tau)
        if abs(err) <= self.nav.goal_yaw_tolerance_rad:
            return None
        return math.copysign(self.nav.recovery_turn_rate_rps, err)

    def replan(self, grid: GridMap, pose: Pose2, obstacles: np.ndarray | None) -> np.ndarray | None:
        goal = self.goal
        assert goal is not None
        layer = None if self._map_only else obstacles
        c = self._goal_costmap
        tol = self.nav.goal_tolerance_m
        margin = window_margin_m(c, tol)
        pts = [np.array([[pose.x, pose.y], [float(goal[0]), float(goal[1])]])]
        if layer is not None and len(layer):
            pts.append(layer)
        grid = known_window(grid, margin, np.vstack(pts))  # the same path as on the whole map
        start, end = (pose.x, pose.y), (float(goal[0]), float(goal[1]))
        esc, wider = self.nav.escape_m, 0  # wider: a margin [cells] the box before asked for
        for grow in (*BOX_GROWTH, 0.0):  # the same path on a box round the robot and the goal, if shown
            if wider:  # that box's path cost more than it could show: the margin it asked for instead
                grow = 0.0
            elif grow == 0.0:
                break
            box = plan_boxed(grid, layer, c, start, end, esc, tol, grow=grow, margin_cells=wider)
            if box.shown:
                return box.path
            wider = box.wider
        planner = Planner(build_costmap(grid, layer, c), escape_m=self.nav.escape_m)
        return planner.plan_near(start, end, tol)

    def check(
        self,
        t: float,
        pose: Pose2,
        grid: GridMap | Callable[[], GridMap],
        lidar_xy: np.ndarray,
        obstacles: np.ndarray | Callable[[], np.ndarray] | None,
        collided: bool,
    ) -> Outcome | None:
        """Progress, blocked path, replan and contact checks; an Outcome when the goal is given up.
        ``grid`` (the map) and ``obstacles`` (the costmap's obstacle points) may be functions, called
        only to replan (the check runs at the lidar rate, a replan every few seconds)."""
        f = self.follower
        if f is None:
            return None
        nav = self.nav
        self._stuck_since = (self._stuck_since if self._stuck_since is not None else t) if collided else None
        rem = f.remaining_m()
        if rem < self._best_remaining - nav.progress_m:
            self._best_remaining, self._progress_t = rem, t
        if f.blocked_by(lidar_xy, nav.block_clearance_m) or t - self._replan_t >= nav.replan_period_s:
            path = self.replan(
                grid() if callable(grid) else grid, pose, obstacles() if callable(obstacles) else obstacles
            )
            self._replan_t = t
            if path is None:
                self.follower = None
                return Outcome.NO_PATH
            self.follower = PathFollower(path, self.robot, self.follower_cfg)
            self._best_remaining = min(self._best_remaining, self.follower.remaining_m())
        if self._stuck_since is not None and t - self._stuck_since >= nav.stuck_timeout_s:
            self.follower = None
            return Outcome.STUCK
        if t - self._progress_t >= nav.progress_timeout_s:
            self.follower = None
            return Outcome.NO_PROGRESS
        return None
