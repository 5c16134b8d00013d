"""What the episode loop keeps beside its objects: the RRT detectors' feed, the coverage and
trajectory trace (with the progress and frame callbacks), and the closing :class:`EpisodeMetrics`."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict

import numpy as np

from explorl.core.rng import make_rng
from explorl.cycle.executor import GoalExecutor
from explorl.cycle.policy import ExplorationPolicy
from explorl.cycle.recovery import LostRecovery
from explorl.decision.base import Candidate, FrontierSelector
from explorl.decision.candidates import CandidateSet
from explorl.frontiers.rrt import RrtDetector
from explorl.sim.coverage import CoverageMeter
from explorl.sim.episode_config import EpisodeConfig
from explorl.sim.episode_metrics import STOPPED_BY_ITSELF, EpisodeMetrics
from explorl.sim.episode_records import EpisodeResult, Frame
from explorl.sim.plant import Plant
from explorl.slam.metrics import ate, map_accuracy, rigid_fit
from explorl.world.gridmap import GridMap
from explorl.world.world import World

ARTEFACT_SHARE = 0.1
"""a goal with fewer of ``coverage_free``'s reference cells among its unknown cells within the gain
radius than this share is toward an artefact
(:attr:`~explorl.sim.episode_metrics.EpisodeMetrics.artefact_goal_s`)"""


class RrtFeed:
    """The global and local RRT detectors; their frontier points of the last ``detector_window_s``."""

    def __init__(self, cfg: EpisodeConfig) -> None:
        start_xy = (0.0, 0.0)  # the map frame's origin is the start pose
        self.cfg = cfg
        self.detectors = [
            RrtDetector(kind, start_xy, make_rng(cfg.seed, "rrt", kind), iterations=cfg.rrt_iterations)
            for kind in ("global", "local")
        ]
        self.hits: list[tuple[float, np.ndarray]] = []
        self._last_t = -math.inf

    def step(self, plant: Plant) -> None:
        t = plant.t
        if t - self._last_t < self.cfg.rrt_period_s - 1e-9:
            return
        self._last_t = t
        t0 = time.perf_counter()
        grid = plant.slam.occupancy.to_gridmap()
        for det in self.detectors:
            found = det.step(grid, (plant.slam.pose.x, plant.slam.pose.y))
            if len(found):
                self.hits.append((t, found))
        while self.hits and self.hits[0][0] < t - self.cfg.detector_window_s:
            self.hits.pop(0)
        plant.add_time("rrt", time.perf_counter() - t0)

    def points(self, t: float) -> np.ndarray | None:
        window = [p for tp, p in self.hits if tp >= t - self.cfg.detector_window_s]
        return np.vstack(window) if window else None


class TraceLog:
    """Coverage (free and known), true and estimated poses once per ``coverage_every_s``; frames."""

    def __init__(
        self,
        cfg: EpisodeConfig,
        meter: CoverageMeter,
        on_progress: Callable[[float, float], None] | None,
        on_frame: Callable[[Frame], None] | None,
        frame_every_s: float,
    ) -> None:
        self.meter, self.on_progress, self.on_frame, self.frame_every_s = (
            meter,
            on_progress,
            on_frame,
            frame_every_s,
        )
        self.every = max(1, round(cfg.coverage_every_s / cfg.sim.dt_s))
        self.t: list[float] = []
        self.free: list[float] = []
        self.known: list[float] = []
        self.true: list[np.ndarray] = []
        self.est: list[np.ndarray] = []
        self.last_cset: CandidateSet | None = None
        self.goal_shares: list[tuple[float, float | None]] = []
        """(decision time, :meth:`CoverageMeter.reference_share` behind its goal); None for a decision
        without a goal, or a goal with no unknown cell near it"""
        self._next_k = 1
        self._next_frame_t = 0.0
        self._measured_version: int | None = None

    def note_decision(
        self, t: float, grid: GridMap, cset: CandidateSet, goal: Candidate | None, radius_m: float
    ) -> None:
        """A decision's candidates (for the frames) and its goal (None: an empty cycle) for the time
        toward artefacts (evaluation only)."""
        self.last_cset = cset
        share = None
        if goal is not None:
            x, y = (float(v) for v in goal.centroid)
            share = self.meter.reference_share(grid, x, y, radius_m)
        self.goal_shares.append((t, share))

    def record(self, plant: Plant) -> None:
        t0 = time.perf_counter()
        occ = plant.slam.occupancy
        rows = None if self._measured_version is None else occ.changed_rows(self._measured_version)
        free, known = self.meter.measure(occ.to_gridmap(), rows)
        self._measured_version = occ.version
        self.t.append(plant.t)
        self.free.append(free)
        self.known.append(known)
        self.true.append(plant.robot.pose.as_array())
        self.est.append(plant.slam.pose.as_array())
        plant.add_time("coverage", time.perf_counter() - t0)
        if self.on_progress is not None:
            self.on_progress(plant.t, free)

    def measure(self, plant: Plant, executor: GoalExecutor) -> None:
        if plant.k >= self._next_k:
            self.record(plant)
            self._next_k = plant.k + self.every
        if self.on_frame is not None and plant.t >= self._next_frame_t - 1e-9:  # steps of dt add up inexactly
            self._next_frame_t = plant.t + self.frame_every_s
            cs, slam = self.last_cset, plant.slam
            self.on_frame(
                Frame(
                    plant.t,
                    plant.robot.pose,
                    slam.pose,
                    slam.occupancy.to_gridmap(),
                    cs.frontier_xy if cs is not None else np.zeros((0, 2)),
                    cs.candidates if cs is not None else [],
                    None if executor.goal is None else executor.goal.copy(),
                    executor.path,
                    slam.keyframe_estimates.copy(),
                    self.free[-1] if self.free else 0.0,
                    slam.state.value,
                    plant.last_scan,
                    plant.odom.pose,
                    (plant.state.v, plant.state.w),
                )
            )


def _first_time(ts: np.ndarray, cov: np.ndarray, level: float) -> float | None:
    idx = np.nonzero(cov >= level)[0]
    return float(ts[idx[0]]) if len(idx) else None


def summarise(
    cfg: EpisodeConfig,
    world: World,
    selector: FrontierSelector,
    plant: Plant,
    policy: ExplorationPolicy,
    recovery: LostRecovery,
    log: TraceLog,
    budget: float,
    stop_reason: str,
    wall0: float,
) -> EpisodeResult:
    """The episode's result once the loop has ended."""
    slam, end_t = plant.slam, plant.t
    if not log.t or log.t[-1] != end_t:
        log.record(plant)
    grid = slam.occupancy_map()
    wall = time.perf_counter() - wall0
    est_kf, truth_kf = slam.keyframe_poses(), slam.keyframe_truth()
    fit = rigid_fit(est_kf, truth_kf, world.spawn) if truth_kf is not None and len(est_kf) else None
    ts, free = np.array(log.t), np.array(log.free)
    acc = map_accuracy(grid, world.truth, world.spawn)
    dms = np.array([d.decision_ms for d in policy.records]) if policy.records else np.zeros(0)
    finished = stop_reason in STOPPED_BY_ITSELF
    fitted_free = None
    if finished and free[-1] < cfg.coverage_threshold and fit is not None and not slam.config.perfect:
        fitted_free = CoverageMeter(world, grid, frame=fit.frame).measure(grid)[0]
    st = policy.stats
    t95 = _first_time(ts, free, 0.95)
    artefact_s, artefact_late_s = toward_artefacts(log.goal_shares, end_t, t95)
    metrics = EpisodeMetrics(
        world=world.name,
        selector=selector.name,
        seed=cfg.seed,
        slam="perfect" if slam.config.perfect else "slam",
        budget=budget,
        start=(world.spawn.x, world.spawn.y, world.spawn.yaw),
        start_source=world.start_source,
        stop_reason=stop_reason,
        exploration_time=end_t if finished else budget,
        completed=bool(finished and free[-1] >= cfg.coverage_threshold),
        coverage_free=float(free[-1]),
        coverage_known=float(log.known[-1]),
        reachable_area_m2=log.meter.reachable_area_m2,
        beyond_radius_m2=round(log.meter.beyond_radius_m2, 2),
        t90=_first_time(ts, free, 0.90),
        t95=t95,
        t99=_first_time(ts, free, 0.99),
        path_length=plant.robot.state.odometer_m,
        map_iou={"free": acc.free_iou, "occupied": acc.occupied_iou},
        ate=ate(est_kf, truth_kf, world.spawn) if fit is not None and truth_kf is not None else None,
        ate_fitted=fit.ate_m if fit is not None else None,
        map_rotation_deg=math.degrees(fit.rotation_rad) if fit is not None else None,
        coverage_free_fitted=fitted_free,
        turning_in_place_s=round(plant.turn_in_place_steps * cfg.sim.dt_s, 6),
        artefact_goal_s=round(artefact_s, 6),
        artefact_goal_after_t95_s=None if t95 is None else round(artefact_late_s, 6),
        loop_closures=slam.loop_closures,
        tracking_lost=sum(e.kind == "lost" for e in slam.events),
        keyframes=slam.n_keyframes,
        decisions=len(policy.records),
        goals_reached=st.reached,
        aborts=st.aborted,
        sweeps=st.sweeps,
        frontiers_left=policy.exhausted if stop_reason == "frontiers_exhausted" else 0,
        recoveries=recovery.started,
        recovered=recovery.recovered,
        costmap_clearings=st.costmap_clearings,
        abort_reasons=dict(st.abort_reasons),
        decision_ms_median=float(np.median(dms)) if len(dms) else None,
        decision_ms_p95=float(np.percentile(dms, 95)) if len(dms) else None,
        wall_time=wall,
        real_time_factor=end_t / wall if wall > 0 else None,
        wall_breakdown={k: round(v, 4) for k, v in plant.timers.items()},
        coverage_curve={
            "t": [round(x, 2) for x in log.t],
            "coverage": [round(x, 5) for x in log.free],
            "coverage_known": [round(x, 5) for x in log.known],
        },
        config=asdict(cfg),
    )
    return EpisodeResult(
        metrics,
        ts,
        free,
        np.array(log.true),
        np.array(log.est),
        grid,
        policy.records,
        policy.outcomes,
        world,
        slam,
        cfg,
    )


def toward_artefacts(
    shares: list[tuple[float, float | None]], end_t: float, t95: float | None
) -> tuple[float, float]:
    """Simulated time from each decision whose goal is toward an artefact (share under
    :data:`ARTEFACT_SHARE`) to the next decision or the end, in all and after ``t95`` (0 without one)."""
    total = late = 0.0
    for k, (t, share) in enumerate(shares):
        if share is None or share >= ARTEFACT_SHARE:
            continue
        t1 = shares[k + 1][0] if k + 1 < len(shares) else end_t
        total += t1 - t
        if t95 is not None:
            late += max(0.0, t1 - max(t, t95))
    return total, late
