"""Configuration of an exploration episode: the world, the selector, the budget and every layer's knobs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

__all__ = ["DEFAULT_BUDGETS_S", "EpisodeConfig", "NavigationConfig", "PolicyConfig", "budget_from_area"]

from explorl.core.config import (
    OdometryNoiseConfig,
    RobotConfig,
    SensorsConfig,
    SimConfig,
    SlamConfig,
)
from explorl.core.errors import ConfigError
from explorl.cycle.executor import NavigationConfig
from explorl.cycle.policy import PolicyConfig
from explorl.decision.candidates import CANDIDATE_SETS, FrontierConfig
from explorl.navigation.costmap import CostmapConfig
from explorl.navigation.follower import FollowerConfig

DEFAULT_BUDGETS_S = {"aws_house": 900.0, "aws_bookstore": 1800.0}
"""the study's simulated-time budgets for the built-in AWS worlds; every other world gets
:func:`budget_from_area`"""

BUDGET_S_PER_M2 = 12.0
"""budget per m^2 of reachable free space: at 0.2 m/s and a 4 m depth range a careful run covers
about 1 m^2 every 4-6 s (the AWS worlds: 154 m^2 in 550-900 s), so 12 s/m^2 leaves room for the slow
selectors; a 150 m^2 generated world keeps the old 1800 s"""
MIN_BUDGET_S = 600.0


def look_around_rad(stop_after_empty: int, hfov_rad: float) -> float:
    """Each empty cycle's turn [rad] when the ``stop_after_empty - 1`` turns before the stop and the
    camera's field of view ``hfov_rad`` together cover the circle (0 when the run stops at the first
    empty cycle)."""
    turns = stop_after_empty - 1
    return max(2 * math.pi - hfov_rad, 0.0) / turns if turns > 0 else 0.0


def budget_from_area(reachable_free_m2: float) -> float:
    """The rule for worlds without a study budget: 12 s per m^2 of free space reachable from the start,
    rounded up to 100 s, at least 600 s."""
    return max(MIN_BUDGET_S, 100.0 * math.ceil(BUDGET_S_PER_M2 * reachable_free_m2 / 100.0))


@dataclass(frozen=True)
class EpisodeConfig:
    world: str = "aws_house"
    """world spec: builtin | GEN:SEED | FILE.yaml | workspace name"""
    selector: str = "nearest"
    seed: int = 0
    budget_s: float | None = None
    """simulated-time budget [s]; None = 900 s aws_house, 1800 s aws_bookstore, else
    :func:`budget_from_area` of the world's reachable free space"""
    start: tuple[float, float, float] | None = None
    """start pose (x, y, yaw) in the world's frame [m, rad]; None = the world's own (a built-in or
    generated world's spawn, or a map file's default start, see ``World.default_start``)"""
    perfect_slam: bool = False
    """perfect localisation (the SLAM estimate is the ground truth)"""
    coverage_threshold: float = 0.95
    """an episode is completed when it stops by itself within the budget with this ``coverage_free``"""
    empty_turn_s: float | None = None
    """an empty decision cycle turns in place this long (at ``NavigationConfig.recovery_turn_rate_rps``)
    before deciding again [s]; the run stops at the ``PolicyConfig.stop_after_empty``-th empty
    decision in a row, so it turns ``stop_after_empty - 1`` times first. None = the look-around:
    turns that together with the depth camera's field of view cover the circle (:meth:`empty_turn`;
    7.85 s twice with the defaults), so the stop rule's "no frontier left" holds for everything the
    robot could see from where it stopped"""
    decide_every_s: float | None = None
    """re-decide at this period even while driving [s] (explore_lite's planner runs at 0.33 Hz: 3 s),
    when the map grew since the last decision (``PolicyConfig.redecide_growth_m2``); a re-decision
    that keeps the goal keeps its path. None = the selector's own (a learned model's training
    cycle), else blocking goals, as the original; ``math.inf`` = blocking goals for every selector"""
    coverage_every_s: float = 1.0
    candidates: str | None = None
    """the candidate set every decision chooses from: None = the selector's own (its ``clustering``),
    or 'mean_shift' (the original's centroids), 'components' (explore_lite's frontier components),
    'union' (both)"""
    detectors: tuple[str, ...] = ("grid",)
    """frontier detectors: 'grid' and/or 'rrt' (global + local RRT, points of the last
    ``detector_window_s`` clustered with the grid's)"""
    detector_window_s: float = 1.0
    rrt_iterations: int = 25
    """iterations per detector every ``rrt_period_s`` (50 Hz by default)"""
    rrt_period_s: float = 0.5
    """the RRT detectors run this often (the map changes at the mapping rate, 2 Hz) [s]"""
    parity: bool = False
    """reproduce the original's choices where they differ: the |x| + |y| < 0.1 centroid filter and
    the always-second-best retry after an abort"""
    lost_recovery: bool = True
    """when SLAM is lost: cancel the goal, turn 180°, drive to the nearby keyframe seeing the most
    landmarks, resume when tracking is back (the original's recovery)"""
    slam: SlamConfig = field(default_factory=SlamConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    odometry: OdometryNoiseConfig = field(default_factory=OdometryNoiseConfig)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    frontiers: FrontierConfig = field(default_factory=FrontierConfig)
    costmap: CostmapConfig = field(default_factory=CostmapConfig)
    follower: FollowerConfig = field(default_factory=FollowerConfig)
    navigation: NavigationConfig = field(default_factory=NavigationConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)

    def __post_init__(self) -> None:
        if self.costmap.robot_radius_m != self.robot.radius_m:
            # one robot radius: the costmap follows the robot
            object.__setattr__(self, "costmap", replace(self.costmap, robot_radius_m=self.robot.radius_m))
        if self.budget_s is not None and not (math.isfinite(self.budget_s) and self.budget_s > 0):
            raise ConfigError(f"budget: must be a positive number of seconds, got {self.budget_s!r}")
        if self.empty_turn_s is not None and not (
            math.isfinite(self.empty_turn_s) and self.empty_turn_s >= 0
        ):
            raise ConfigError(f"empty_turn: must be a number of seconds >= 0, got {self.empty_turn_s!r}")
        if self.decide_every_s is not None and not self.decide_every_s > 0:
            raise ConfigError(
                f"decide_every: must be a positive number of seconds (inf: blocking goals), "
                f"got {self.decide_every_s!r}"
            )
        if self.start is not None and (len(self.start) != 3 or not all(math.isfinite(v) for v in self.start)):
            raise ConfigError(f"start: must be three finite numbers x, y, yaw, got {self.start!r}")
        if self.candidates is not None and self.candidates not in CANDIDATE_SETS:
            raise ConfigError(f"candidates: {self.candidates!r} is not one of {', '.join(CANDIDATE_SETS)}")
        bad = [d for d in self.detectors if d not in ("grid", "rrt")]
        if bad or not self.detectors:
            raise ConfigError(
                f"EpisodeConfig.detectors: choose from grid, rrt; got {','.join(self.detectors)!r}"
            )

    def empty_turn(self) -> float:
        """How long an empty decision cycle turns [s]: ``empty_turn_s``, or the look-around
        (:func:`look_around_rad` at ``NavigationConfig.recovery_turn_rate_rps``)."""
        if self.empty_turn_s is not None:
            return self.empty_turn_s
        rad = look_around_rad(self.policy.stop_after_empty, self.sensors.depth.hfov_rad)
        return rad / self.navigation.recovery_turn_rate_rps

    def budget_for(
        self, world_name: str, reachable_free_m2: float | None = None, builtin: bool = True
    ) -> float:
        """The budget: ``budget_s`` when given, the study's for a built-in AWS world, else the area rule
        (``reachable_free_m2`` required then)."""
        if self.budget_s is not None:
            return self.budget_s
        if builtin and world_name in DEFAULT_BUDGETS_S:
            return DEFAULT_BUDGETS_S[world_name]
        if reachable_free_m2 is None:
            raise ConfigError(
                f"budget: world {world_name!r} needs its reachable free area for the budget rule"
            )
        return budget_from_area(reachable_free_m2)
