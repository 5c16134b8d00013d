"""One episode's figures as a typed record: :class:`EpisodeMetrics` (``to_dict`` for metrics.json and
the store, ``from_dict`` to read them back)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

STOPPED_BY_ITSELF = ("no_frontiers", "frontiers_exhausted")
"""stop reasons of a run that ended before its budget (``exploration_time`` is then its end)"""


@dataclass
class EpisodeMetrics:
    world: str
    selector: str
    seed: int
    slam: str
    """'slam' or 'perfect'"""
    budget: float
    """simulated-time budget [s]"""
    start: tuple[float, float, float]
    """start pose in the world's frame (x, y, yaw) [m, rad]"""
    start_source: str
    """'world' (a layout's spawn), 'default' (a map file's default start) or 'given'"""
    stop_reason: str
    """'no_frontiers' (no reachable frontier left), 'frontiers_exhausted' (only frontiers whose region
    failed through every retry and sweep), 'budget'"""
    exploration_time: float
    """end of the run when it stopped by itself, else the budget [s]"""
    completed: bool
    """stopped by itself with ``coverage_free`` >= the threshold (0.95)"""
    coverage_free: float
    """truth-free cells reachable from the start that the map marks free, over all of them"""
    coverage_known: float
    """the same cells marked free or occupied (the figure before coverage_free)"""
    reachable_area_m2: float
    t90: float | None
    """first time coverage_free reached 90 % [s]"""
    t95: float | None
    t99: float | None
    path_length: float
    """[m]"""
    map_iou: dict[str, float]
    """{'free': ..., 'occupied': ...} against the truth"""
    ate: float | None
    """keyframe ATE [m] (None with perfect SLAM)"""
    loop_closures: int
    tracking_lost: int
    keyframes: int
    decisions: int
    goals_reached: int
    aborts: int
    sweeps: int
    """decisions that retried a blacklisted region (the final sweep)"""
    frontiers_left: int
    """reachable candidates left in exhausted regions when the run stopped"""
    recoveries: int
    recovered: int
    costmap_clearings: int
    abort_reasons: dict[str, int]
    decision_ms_median: float | None
    decision_ms_p95: float | None
    wall_time: float
    real_time_factor: float | None
    wall_breakdown: dict[str, float]
    coverage_curve: dict[str, list[float]]
    """{'t': [...], 'coverage': [...] (coverage_free), 'coverage_known': [...]}"""
    beyond_radius_m2: float = 0.0
    """reference free space (of ``coverage_free``) the planner cannot bring the robot to even with its
    bare radius (its last resort when boxed in): behind an opening whose cells, on the truth at the
    map's resolution, leave no centre farther than the robot radius from a wall; a run that leaves
    about this much unmapped did all its radius allows"""
    ate_fitted: float | None = None
    """keyframe ATE [m] after the best rigid fit of the trajectory to the truth: the error left once the
    map frame's own offset (the whole map turned and shifted about the start) is removed"""
    map_rotation_deg: float | None = None
    """that fit's rotation [deg]: how far the whole map is turned against the truth about the start"""
    coverage_free_fitted: float | None = None
    """``coverage_free`` of the final map with its frame put where that fit puts it, for a run that
    stopped by itself short of the threshold (else None): a diagnosis, not the rule, which aligns by the
    start pose; near 1 when the map is complete and only its frame is turned"""
    turning_in_place_s: float | None = None
    """simulated time the robot turned without translating [s]: the follower's turns toward a path
    more than 0.6 rad off its heading, the arrival and look-around turns, turns while blocked (None in
    files written before it was counted)"""
    artefact_goal_s: float | None = None
    """simulated time toward goals whose unknown cells within the gain radius (1 m) are under 10 %
    ``coverage_free``'s reference cells, from each such decision to the next [s]: frontiers in front of
    wall faces the lidar never hit, which add nothing to ``coverage_free`` (evaluation only; None in
    files written before it was counted)"""
    artefact_goal_after_t95_s: float | None = None
    """the part of ``artefact_goal_s`` after ``t95`` [s] (None without a t95)"""
    config: dict[str, Any] = field(default_factory=dict)

    def to_dict(self, with_config: bool = True) -> dict[str, Any]:
        d = asdict(self)
        d["start"] = list(self.start)
        if not with_config:
            d.pop("config")
        return d

    @staticmethod
    def from_dict(d: dict[str, Any]) -> EpisodeMetrics:
        """Back from :meth:`to_dict` (unknown keys are ignored, so older files still read)."""
        names = {f.name for f in fields(EpisodeMetrics)}
        kw = {k: v for k, v in d.items() if k in names}
        if "start" in kw:
            kw["start"] = tuple(kw["start"])
        return EpisodeMetrics(**kw)
