"""The exploration node's decisions without ROS: candidates on a map, a selector, the abort policy.

:class:`Explorer` is what ``explorl ros explore`` runs on every map and pose it receives; it has no
ROS import, so it is tested like the rest of the exploration loop. The policy is the episode's:
after an abort within ``retry_radius_m`` of where the goal was sent, the next decision excludes that
goal (the next best is tried); a region that failed or was visited ``blacklist_after`` times is
blacklisted; ``stop_after_empty`` decisions in a row without a candidate end the exploration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from explorl.core.errors import ConfigError
from explorl.core.types import Pose2
from explorl.decision.base import DecisionContext, FrontierSelector
from explorl.decision.candidates import CandidateSet, FrontierConfig, find_candidates
from explorl.decision.heuristics import make_selector
from explorl.navigation.costmap import CostmapConfig, build_costmap
from explorl.navigation.planner import Planner
from explorl.world.gridmap import GridMap


@dataclass(frozen=True)
class ExploreParams:
    """``explorl ros explore``'s parameters; the node reads each from ``~name`` on the parameter
    server, the CLI takes ``--name`` (same names, same defaults)."""

    selector: str = "nearest"
    map_topic: str = "/map"
    pose_source: str = "tf"
    """'tf' (global_frame -> robot_frame) or 'odom' (``odom_topic``, taken as the map frame)"""
    odom_topic: str = "/odom"
    global_frame: str = "map"
    robot_frame: str = "base_footprint"
    move_base: str = "move_base"
    """the action namespace of move_base"""
    decide_period_s: float = 0.5
    goal_timeout_s: float = 180.0
    """a goal with no result after this long is cancelled and counts as aborted"""
    server_timeout_s: float = 10.0
    """wait this long for the move_base server before logging an error and waiting again"""
    retry_radius_m: float = 2.0
    blacklist_after: int = 2
    blacklist_radius_m: float = 0.75
    stop_after_empty: int = 3
    empty_wait_s: float = 2.0
    """pause after a decision without candidates (the map may still grow)"""
    seed: int = 0
    summary: str = ""
    """write a JSON summary here when the node stops ('' for none)"""

    def __post_init__(self) -> None:
        if self.pose_source not in ("tf", "odom"):
            raise ConfigError(f"pose_source: {self.pose_source!r} is not 'tf' or 'odom'")
        for name in ("decide_period_s", "goal_timeout_s", "server_timeout_s", "retry_radius_m"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{name}: must be a positive number, got {v!r}")
        if self.stop_after_empty < 1 or self.blacklist_after < 1:
            raise ConfigError("stop_after_empty and blacklist_after must be >= 1")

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


@dataclass
class Decision:
    goal: np.ndarray
    """(x, y) in the map frame"""
    index: int
    candidates: CandidateSet
    hallucinated: list[np.ndarray] = field(default_factory=list)
    """ExplORB's hallucinated nodes per candidate, for the markers"""


@dataclass
class ExploreStats:
    decisions: int = 0
    goals_sent: int = 0
    reached: int = 0
    aborted: int = 0
    timeouts: int = 0
    retries: int = 0
    empty: int = 0
    bad_messages: int = 0
    blacklisted: int = 0
    finished: bool = False
    stop_reason: str = ""

    def as_dict(self) -> dict[str, Any]:
        return dict(vars(self))


class Explorer:
    def __init__(
        self,
        params: ExploreParams,
        selector: FrontierSelector | None = None,
        frontiers: FrontierConfig | None = None,
        costmap: CostmapConfig | None = None,
    ) -> None:
        self.params = params
        self.selector = selector or make_selector(params.selector)
        self.frontiers = frontiers or FrontierConfig()
        self.costmap = costmap or CostmapConfig()
        self.rng = np.random.default_rng(params.seed)
        self.stats = ExploreStats()
        self.empty_cycles = 0
        self.failures: list[tuple[float, float]] = []
        self.blacklist: list[tuple[float, float, float]] = []
        self.exclude: list[tuple[float, float, float]] = []
        self.last: Decision | None = None
        self.sent_from: Pose2 | None = None

    @property
    def finished(self) -> bool:
        return self.empty_cycles >= self.params.stop_after_empty

    def decide(self, grid: GridMap, pose: Pose2, t: float) -> Decision | None:
        """The next goal, or None (no candidate: counts towards the stop rule)."""
        cm = build_costmap(grid, None, self.costmap)
        planner = Planner(cm)
        planner.from_robot(pose.x, pose.y)
        cset = find_candidates(
            grid, pose, cm, planner, self.selector.clustering, self.frontiers, self.blacklist + self.exclude
        )
        self.exclude = []
        self.stats.decisions += 1
        if not cset.candidates:
            self.empty_cycles += 1
            self.stats.empty += 1
            if self.finished:
                self.stats.finished = True
                self.stats.stop_reason = "no_frontiers"
            self.last = None
            return None
        self.empty_cycles = 0
        ctx = DecisionContext(t, pose, cset.candidates, grid, None, None, self.rng)
        idx = self.selector.select(ctx)
        if idx is None:
            return None
        hal = [h.nodes for h in getattr(self.selector, "last", [])]
        self.last = Decision(cset.candidates[idx].position.copy(), int(idx), cset, hal)
        self.sent_from = pose
        self.stats.goals_sent += 1
        return self.last

    def outcome(self, result: str, pose: Pose2) -> None:
        """'reached', 'aborted' or 'timeout' for the last goal, with the robot's pose now."""
        if self.last is None:
            return
        gx, gy = float(self.last.goal[0]), float(self.last.goal[1])
        if result == "reached":
            self.stats.reached += 1
        else:
            self.stats.aborted += 1
            if result == "timeout":
                self.stats.timeouts += 1
            if self.sent_from is not None and pose.distance_to(self.sent_from) <= self.params.retry_radius_m:
                self.exclude = [(gx, gy, 0.3)]
                self.stats.retries += 1
        near = [
            f for f in self.failures if math.hypot(f[0] - gx, f[1] - gy) <= self.params.blacklist_radius_m
        ]
        self.failures.append((gx, gy))
        if len(near) + 1 >= self.params.blacklist_after:
            self.blacklist.append((gx, gy, self.params.blacklist_radius_m))
            self.stats.blacklisted += 1
        self.last = None
