"""Configuration of an exploration episode: the world, the selector, the budget and every layer's knobs."""

from __future__ import annotations

from dataclasses import dataclass, field

from explorl.core.config import (
    OdometryNoiseConfig,
    RobotConfig,
    SensorsConfig,
    SimConfig,
    SlamConfig,
)
from explorl.decision.candidates import FrontierConfig
from explorl.navigation.costmap import CostmapConfig
from explorl.navigation.follower import FollowerConfig

DEFAULT_BUDGETS_S = {"aws_house": 900.0, "aws_bookstore": 1800.0}
"""simulated-time budgets of the study; other worlds get ``fallback_budget_s``"""


@dataclass(frozen=True)
class NavigationConfig:
    lidar_interval_s: float = 0.5
    """the lidar feeds the costmap and the blocked-path check this often [s]"""
    replan_period_s: float = 10.0
    """the path to the goal is replanned on the current map this often [s]"""
    progress_timeout_s: float = 30.0
    """abort when the remaining path has not shrunk by ``progress_m`` for this long [s] (explore_lite)"""
    progress_m: float = 0.25
    stuck_timeout_s: float = 3.0
    """abort after this long in continuous contact [s]"""
    recovery_turn_s: float = 3.0
    """after a stuck abort, turn in place this long before the next decision [s]"""
    retry_radius_m: float = 2.0
    """on abort within this distance of where the goal was sent, try the next-best candidate [m]"""
    blacklist_after: int = 2
    """failures of goals within ``blacklist_radius_m`` of each other that blacklist the region"""
    blacklist_radius_m: float = 0.75
    block_clearance_m: float = 0.2
    """a lidar hit this close to the next 1.5 m of path blocks it [m]"""
    recovery_turn_rate_rps: float = 0.3
    """turn rate of the SLAM-lost recovery (below the camera's 0.35 rad/s blur onset) [rad/s]"""
    escape_m: float = 0.3
    """the planner may cross inscribed cells this close to the robot [m]"""
    clearing_escape_m: float = 0.6
    """... and this close when every candidate was unreachable (after clearing the bumper layer) [m]"""
    recovery_grace_m: float = 1.5
    """no new recovery until the robot has driven this far since the last one [m]: a goal beyond a blank
    wall would otherwise loop (turn to it, get lost, turn back, relocalise, turn to it...)"""
    recovery_keyframe_radius_m: float = 2.0
    """the recovery drives to the keyframe within this distance that observed the most landmarks [m]"""


@dataclass(frozen=True)
class EpisodeConfig:
    world: str = "aws_house"
    """world spec: builtin | GEN:SEED | FILE.yaml | workspace name"""
    selector: str = "nearest"
    seed: int = 0
    budget_s: float | None = None
    """simulated-time budget [s]; None = 900 s house, 1800 s bookstore, ``fallback_budget_s`` else"""
    fallback_budget_s: float = 1800.0
    perfect_slam: bool = False
    """perfect localisation (the SLAM estimate is the ground truth)"""
    coverage_threshold: float = 0.95
    """an episode is completed when it stops by itself within the budget with this coverage"""
    stop_after_empty: int = 3
    """stop after this many consecutive decision cycles without a valid candidate"""
    empty_turn_s: float = 4.0
    """an empty decision cycle turns in place this long before deciding again [s]"""
    decide_every_s: float | None = None
    """re-decide at this period even while driving [s]; None = blocking goals, as the original"""
    coverage_every_s: float = 1.0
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

    def __post_init__(self) -> None:
        from explorl.core.errors import ConfigError

        bad = [d for d in self.detectors if d not in ("grid", "rrt")]
        if bad or not self.detectors:
            raise ConfigError(
                f"EpisodeConfig.detectors: choose from grid, rrt; got {','.join(self.detectors)!r}"
            )

    def budget_for(self, world_name: str) -> float:
        if self.budget_s is not None:
            return self.budget_s
        return DEFAULT_BUDGETS_S.get(world_name, self.fallback_budget_s)
