"""The exploration node's decisions without ROS: candidates on a map, a selector, the abort policy.

:class:`Explorer` is what ``explorl ros explore`` runs on every map and pose it receives; it has no
ROS import, so it is tested like the rest of the exploration loop. The policy is the episode's own
:class:`~explorl.cycle.policy.ExplorationPolicy` (retry, blacklist, final sweep, stop rule), and the
goal sent is the candidate's reachable goal, as in the simulator.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from explorl.core.errors import ConfigError
from explorl.core.types import Pose2
from explorl.cycle.executor import NavigationConfig, Outcome
from explorl.cycle.policy import ExplorationPolicy, PolicyConfig, PolicyStats, redecision_period
from explorl.cycle.registry import make_selector
from explorl.decision.base import Choice, DecisionContext, FrontierSelector
from explorl.decision.candidates import CANDIDATE_SETS, CandidateSet, FrontierConfig
from explorl.navigation.costmap import CostmapConfig
from explorl.navigation.obstacle_layer import ObstacleLayer
from explorl.ros.convert import scan_beams, scan_points
from explorl.ros.pose_graph import PoseGraphData
from explorl.ros.pose_graph import decode as decode_graph
from explorl.sim.episode_config import EpisodeConfig
from explorl.world.gridmap import GridMap


@dataclass(frozen=True)
class ExploreParams:
    """``explorl ros explore``'s parameters; the node reads each from ``~name`` on the parameter
    server, the CLI takes ``--name`` (same names, same defaults)."""

    selector: str = "nearest"
    candidates: str = ""
    """candidate set: '' (the selector's own), 'mean_shift', 'components' or 'union'"""
    map_topic: str = "/map"
    pose_source: str = "tf"
    """'tf' (global_frame -> robot_frame) or 'odom' (``odom_topic``, taken as the map frame)"""
    odom_topic: str = "/odom"
    scan_topic: str = "/scan"
    """the lidar: the candidates' obstacle layer, as in move_base's costmap ('' for none: candidates
    on the map alone)"""
    obstacle_layer: bool = True
    """keep every scan's returns until a later beam passes through them (costmap_2d's obstacle layer,
    the simulator's ``NavigationConfig.obstacle_layer``); False: the latest scan only"""
    global_frame: str = "map"
    robot_frame: str = "base_footprint"
    move_base: str = "move_base"
    """the action namespace of move_base"""
    decide_period_s: float = 0.5
    decide_every_s: float = 0.0
    """re-decide at this period while move_base drives, when the map grew [s] (a new goal preempts
    the old one; the same goal is not resent); 0: the selector's own (blocking goals, a learned
    model's training cycle); inf: blocking goals"""
    end_when_seen: bool = False
    """cancel a goal as soon as its frontier has been mapped, and decide again"""
    goal_timeout_s: float = 180.0
    """a goal with no result after this long is cancelled and counts as aborted"""
    server_timeout_s: float = 10.0
    """wait this long for the move_base server before logging an error and waiting again"""
    retry_radius_m: float = 2.0
    blacklist_after: int = 2
    blacklist_radius_m: float = 0.75
    stop_after_empty: int = 3
    map_wait_s: float = 3.0
    """after a goal ends, wait up to this long for a map stamped after it, so the next decision does
    not send the robot to a frontier it has already seen (0: decide on the map at hand)"""
    empty_wait_s: float = 2.0
    """pause after a decision without candidates (the map may still grow), when ``empty_turn_rad``
    is 0"""
    empty_turn_rad: float = EpisodeConfig().empty_turn() * NavigationConfig.recovery_turn_rate_rps
    """after a decision without candidates that does not end the run, turn in place by this much
    (counter-clockwise, a move_base goal at the robot's position), as far as the simulator's empty
    cycle turns (its look-around: 2.36 rad, so that the two turns before the stop and a 90° camera
    cover the circle), so a camera with a narrow field of view sees round the robot before it stops;
    then decide again on a map made after the turn. 0: wait ``empty_wait_s`` instead"""
    graph_topic: str = "/explorl/pose_graph"
    """ExplORB's pose graph (std_msgs/Float64MultiArray, :mod:`explorl.ros.pose_graph`), read when the
    selector needs it ('' for none: ExplORB then takes the nearest candidate)"""
    seed: int = 0
    summary: str = ""
    """write a JSON summary here when the node stops ('' for none)"""

    def __post_init__(self) -> None:
        if self.candidates and self.candidates not in CANDIDATE_SETS:
            raise ConfigError(f"candidates: {self.candidates!r} is not '', {', '.join(CANDIDATE_SETS)}")
        if self.pose_source not in ("tf", "odom"):
            raise ConfigError(f"pose_source: {self.pose_source!r} is not 'tf' or 'odom'")
        for name in ("decide_period_s", "goal_timeout_s", "server_timeout_s", "retry_radius_m"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{name}: must be a positive number, got {v!r}")
        if not (isinstance(self.decide_every_s, int | float) and self.decide_every_s >= 0):
            v = self.decide_every_s
            raise ConfigError(f"decide_every_s: must be >= 0 (0: the selector's own), got {v!r}")
        if not (math.isfinite(self.map_wait_s) and self.map_wait_s >= 0):
            raise ConfigError(f"map_wait_s: must be a number >= 0, got {self.map_wait_s!r}")
        if self.stop_after_empty < 1 or self.blacklist_after < 1:
            raise ConfigError("stop_after_empty and blacklist_after must be >= 1")
        if not (math.isfinite(self.empty_turn_rad) and 0 <= self.empty_turn_rad < math.pi):
            raise ConfigError(
                f"empty_turn_rad: must be >= 0 and below pi (move_base turns the short way), "
                f"got {self.empty_turn_rad!r}"
            )

    @staticmethod
    def from_mapping(values: dict[str, Any]) -> ExploreParams:
        """From a dict of parameter values (unknown keys refused, types coerced like the defaults)."""
        known = {f.name: f for f in fields(ExploreParams)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ConfigError(f"unknown parameter(s): {', '.join(unknown)}; known: {', '.join(known)}")
        out: dict[str, Any] = {}
        defaults = ExploreParams()
        for k, v in values.items():
            kind = type(getattr(defaults, k))
            try:
                out[k] = kind(v)
            except (TypeError, ValueError):
                raise ConfigError(f"{k}: expected {kind.__name__}, got {v!r}") from None
        return ExploreParams(**out)


class ScanObstacles:
    """The node's obstacle points for the candidates' costmap, as the simulator's plant gives them:
    the latest scan's returns and, with ``keep``, every scan integrated once into an
    :class:`~explorl.navigation.obstacle_layer.ObstacleLayer` that follows the map, whose marks count
    where the map does not hold the cell free."""

    def __init__(self, keep: bool = True) -> None:
        self.keep = keep
        self.layer: ObstacleLayer | None = None
        self.latest: np.ndarray | None = None
        self._stamp: float | None = None

    def add(
        self, grid: GridMap, pose: Pose2, scan: tuple[float, float, float, float, Any], stamp: float
    ) -> None:
        """The scan ``(angle_min, angle_increment, range_min, range_max, ranges)`` stamped ``stamp``,
        seen from ``pose`` (map frame); a scan already added is not added again."""
        if stamp == self._stamp:
            return
        self._stamp = stamp
        self.latest = scan_points(*scan, pose)
        if self.keep:
            ends, hit = scan_beams(*scan, pose)
            self.layer = (self.layer or ObstacleLayer.like(grid)).follow(grid)
            self.layer.update(pose.x, pose.y, ends, hit)

    def points(self, grid: GridMap | None, fresh: bool) -> np.ndarray | None:
        """The latest scan's returns when ``fresh``, and the layer's marks on cells ``grid`` does not
        hold free; None when there is neither."""
        parts = [self.latest] if fresh and self.latest is not None else []
        if self.keep and self.layer is not None and grid is not None:
            self.layer = self.layer.follow(grid)
            parts.append(self.layer.points(unless_free=grid))
        return np.vstack(parts) if parts else None


@dataclass
class Decision:
    goal: np.ndarray
    """(x, y) in the map frame: the candidate's reachable goal (the end of its path)"""
    index: int
    candidates: CandidateSet
    hallucinated: list[np.ndarray] = field(default_factory=list)
    """ExplORB's hallucinated nodes per candidate, for the markers"""

    @property
    def centroid(self) -> np.ndarray:
        return self.candidates.candidates[self.index].centroid

    def look_yaw(self, pose: Pose2) -> float:
        """The goal's orientation: facing the frontier's centroid from the goal, as the simulator
        turns on arrival; when the two coincide, the heading from the robot to the goal."""
        c = self.centroid
        dx, dy = float(c[0] - self.goal[0]), float(c[1] - self.goal[1])
        if math.hypot(dx, dy) < 0.1:
            dx, dy = float(self.goal[0]) - pose.x, float(self.goal[1]) - pose.y
        return math.atan2(dy, dx)


class Explorer:
    """The ROS node's side of the decision cycle: the shared :class:`ExplorationPolicy` on the maps and
    poses the node receives, with move_base as the goal executor."""

    def __init__(
        self,
        params: ExploreParams,
        selector: FrontierSelector | None = None,
        frontiers: FrontierConfig | None = None,
        costmap: CostmapConfig | None = None,
    ) -> None:
        self.params = params
        self.selector = selector or make_selector(params.selector)
        self.rng = np.random.default_rng(params.seed)
        self.policy = ExplorationPolicy(
            PolicyConfig(
                retry_radius_m=params.retry_radius_m,
                blacklist_after=params.blacklist_after,
                blacklist_radius_m=params.blacklist_radius_m,
                stop_after_empty=params.stop_after_empty,
                end_when_seen=params.end_when_seen,
            ),
            frontiers,
            costmap,
            params.candidates or self.selector.clustering,
        )
        self.decide_every_s = redecision_period(params.decide_every_s, self.selector)
        """the re-decision period while a goal is under way (None: blocking goals)"""
        self.last: Decision | None = None
        self.graph: PoseGraphData | None = None
        """the latest pose graph received (selectors with ``needs_graph``)"""
        self.graph_decisions = 0
        """decisions taken with a pose graph"""

    def set_graph(self, dims: list[tuple[str, int, int]], data: Any) -> None:
        """Take a pose-graph message (its layout and data); a malformed one raises BadMessage and the
        previous graph stays."""
        self.graph = decode_graph(dims, data)

    @property
    def stats(self) -> PolicyStats:
        return self.policy.stats

    @property
    def finished(self) -> bool:
        return self.policy.finished

    def redecision_due(self, grid: GridMap, t: float) -> bool:
        """Whether the goal under way is re-decided now (:attr:`decide_every_s` passed and the map
        grew since the last decision)."""
        return self.policy.redecision_due(t, grid.known_area_m2, self.decide_every_s)

    def goal_seen(self, grid: GridMap) -> bool:
        """Whether the goal under way is to be cancelled: its frontier was mapped (``end_when_seen``)."""
        return self.policy.goal_seen(grid)

    def drop_goal(self, pose: Pose2, t: float = 0.0) -> None:
        """The goal under way was cancelled because a re-decision found no candidate."""
        self.policy.outcome(Outcome.REPLACED, pose, t)

    @property
    def kept(self) -> bool:
        """Whether the last decision chose the goal under way (then it is not sent again)."""
        return self.policy.kept

    def decide(
        self,
        grid: GridMap,
        pose: Pose2,
        t: float,
        obstacles: np.ndarray | None = None,
        under_way: np.ndarray | None = None,
    ) -> Decision | None:
        """The next goal, or None (no candidate: counts towards the stop rule). ``obstacles``: the
        latest lidar returns in the map frame (the costmap's obstacle layer), if any; ``under_way``:
        the goal move_base is driving to, when this is a re-decision."""
        t0 = time.perf_counter()
        cset, _ = self.policy.candidates(grid, pose, obstacles)
        ctx = DecisionContext(t, pose, cset.candidates, grid, None, under_way, self.rng)
        if self.selector.needs_graph and self.graph is not None and cset.candidates:
            g = self.graph
            ctx.graph = g.at_threshold(getattr(self.selector, "graph_min_shared", None))
            ctx.keyframe_landmarks, ctx.landmark_ids, ctx.landmark_xy = (
                g.keyframe_landmarks,
                g.landmark_ids,
                g.landmark_xy,
            )
            self.graph_decisions += 1
        t1 = time.perf_counter()
        choice = self.policy.adjust(self.selector.select(ctx)) if cset.candidates else Choice(None)
        t2 = time.perf_counter()
        ms, sel_ms = (t2 - t0) * 1e3, (t2 - t1) * 1e3
        cand = self.policy.commit(t, pose, cset, choice, ms, sel_ms, grid.known_area_m2())
        if cand is None or choice.index is None:
            self.last = None
            return None
        self.last = Decision(cand.goal.copy(), choice.index, cset, list(choice.overlays))
        return self.last

    def outcome(self, result: str, pose: Pose2, t: float = 0.0) -> None:
        """'reached', 'aborted', 'timeout', 'seen' or 'cancelled' for the last goal, with the robot's
        pose now."""
        if self.last is None:
            return
        self.policy.outcome(Outcome(result), pose, t)
        self.last = None
