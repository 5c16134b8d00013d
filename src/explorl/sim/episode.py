"""The exploration episode: decide, drive until the goal is reached or given up, decide again.

A short loop over the decision cycle's objects: the :class:`~explorl.sim.plant.Plant` (robot,
odometry, sensors, SLAM), the :class:`~explorl.cycle.policy.ExplorationPolicy` (candidates, retry,
blacklist and sweep, the stop rule, the records), the :class:`~explorl.cycle.executor.GoalExecutor`
(follow, replan, blocked / stuck / no progress) and the :class:`~explorl.cycle.recovery.LostRecovery`.
Every 0.1 s step the executor commands the robot and the SLAM advances; twice a second the lidar
feeds the costmap and the executor's checks; once a second coverage is measured against the ground
truth (evaluation only). An empty decision cycle turns in place (``EpisodeConfig.empty_turn``: by default a
look-around that covers the circle by the stop); the policy's
stop rule or the budget ends the episode.

``run_episode(EpisodeConfig(...)) -> EpisodeResult`` is the API the CLI, the experiment runner, the
Gymnasium env and the ROS bridge build on; ``episode_steps(external=True)`` hands every decision out.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Generator

import numpy as np

from explorl.core.memory import trim
from explorl.core.rng import make_rng
from explorl.core.timing import stage
from explorl.core.types import Pose2
from explorl.cycle.executor import GoalExecutor, Outcome
from explorl.cycle.policy import ExplorationPolicy, redecision_period
from explorl.cycle.recovery import LostRecovery, strongest_keyframe
from explorl.cycle.registry import make_selector
from explorl.decision.base import Candidate, Choice, DecisionContext, FrontierSelector
from explorl.navigation.costmap import build_costmap
from explorl.navigation.follower import PathFollower
from explorl.navigation.planner import Planner
from explorl.sim.coverage import CoverageMeter
from explorl.sim.episode_config import DEFAULT_BUDGETS_S, EpisodeConfig, NavigationConfig
from explorl.sim.episode_metrics import EpisodeMetrics
from explorl.sim.episode_records import DecisionRecord, EpisodeResult, Frame, decision_rows
from explorl.sim.episode_summary import RrtFeed, TraceLog, summarise
from explorl.sim.plant import Plant
from explorl.slam.system import Slam, TrackingState
from explorl.world.gridmap import GridMap
from explorl.world.registry import load_world
from explorl.world.world import World

__all__ = [
    "DEFAULT_BUDGETS_S",
    "DecisionRecord",
    "EpisodeConfig",
    "EpisodeMetrics",
    "EpisodeResult",
    "Frame",
    "NavigationConfig",
    "decision_rows",
    "episode_steps",
    "prepare_world",
    "run_episode",
]


def run_episode(
    config: EpisodeConfig | None = None,
    *,
    world: World | None = None,
    selector: FrontierSelector | None = None,
    on_frame: Callable[[Frame], None] | None = None,
    frame_every_s: float = 5.0,
    on_progress: Callable[[float, float], None] | None = None,
    workspace: str | None = None,
    on_plant: Callable[[Plant], None] | None = None,
) -> EpisodeResult:
    """Run one exploration episode; ``on_frame`` gets a :class:`Frame` every ``frame_every_s``,
    ``on_progress(t, coverage_free)`` once per simulated second, ``on_plant`` the :class:`Plant` once
    it is built."""
    steps = episode_steps(
        config,
        world=world,
        selector=selector,
        on_frame=on_frame,
        frame_every_s=frame_every_s,
        on_progress=on_progress,
        workspace=workspace,
        on_plant=on_plant,
    )
    try:
        next(steps)  # the selector decides inside: the generator never yields
    except StopIteration as done:
        result: EpisodeResult = done.value
        return result
    raise AssertionError("episode_steps yielded without external=True")


def prepare_world(cfg: EpisodeConfig, world: World | None = None, workspace: str | None = None) -> World:
    """The episode's world with ``cfg.start`` applied (checked against the robot radius)."""
    if world is None:
        world = load_world(cfg.world, seed=cfg.seed, workspace=workspace)
    if cfg.start is not None and (world.spawn.as_array() != np.asarray(cfg.start, float)).any():
        world = world.with_start(Pose2(*cfg.start))
    return world


def episode_steps(
    config: EpisodeConfig | None = None,
    *,
    world: World | None = None,
    selector: FrontierSelector | None = None,
    on_frame: Callable[[Frame], None] | None = None,
    frame_every_s: float = 5.0,
    on_progress: Callable[[float, float], None] | None = None,
    workspace: str | None = None,
    external: bool = False,
    on_plant: Callable[[Plant], None] | None = None,
) -> Generator[DecisionContext, int | None, EpisodeResult]:
    """The episode as a generator; with ``external`` it yields the :class:`DecisionContext` of every
    decision that has candidates and takes the chosen candidate index through ``send`` (the Gymnasium
    env's step). ``selector`` still supplies the clustering and whether the graph is needed; its
    ``select`` is not called. The generator's return value is the :class:`EpisodeResult`.
    ``on_plant`` gets the episode's :class:`Plant` once it is built (e.g. to re-draw its noise)."""
    cfg = config or EpisodeConfig()
    wall0 = time.perf_counter()
    world = prepare_world(cfg, world, workspace)
    selector = selector or make_selector(cfg.selector)
    plant = Plant(cfg, world)
    if on_plant is not None:
        on_plant(plant)
    slam, nav = plant.slam, cfg.navigation
    empty_turn = cfg.empty_turn()
    clustering = cfg.candidates or selector.clustering
    decide_every = redecision_period(cfg.decide_every_s, selector)  # inf: blocking, whatever its own
    policy = ExplorationPolicy(
        cfg.policy,
        cfg.frontiers,
        cfg.costmap,
        clustering,
        use_grid="grid" in cfg.detectors or clustering == "components",
        origin_filter=cfg.parity,
        escape_m=nav.escape_m,
        clearing_escape_m=nav.clearing_escape_m,
        parity=cfg.parity,
    )
    executor = GoalExecutor(nav, cfg.robot, cfg.follower, cfg.costmap)
    recovery = LostRecovery(nav, cfg.lost_recovery)
    meter = CoverageMeter(world, slam.occupancy.to_gridmap(), cfg.costmap.robot_radius_m)
    trim()  # building the world and the meter's references freed GBs on a big map
    budget = cfg.budget_for(world.name, meter.reachable_area_m2, builtin=world.layout is not None)
    rrt = RrtFeed(cfg) if "rrt" in cfg.detectors else None
    log = TraceLog(cfg, meter, on_progress, on_frame, frame_every_s)
    sel_rng = make_rng(cfg.seed, "selector")
    turn_until, stop_reason = -math.inf, "budget"

    for _ in range(round(budget / cfg.sim.dt_s)):
        t, pose = plant.t, slam.pose
        lost, ok = slam.state is TrackingState.LOST, slam.state is TrackingState.OK
        if recovery.update(lost, ok, pose, plant.robot.state.odometer_m, t) and executor.active:
            executor.stop()
            policy.outcome(Outcome.CANCELLED, pose, t, slam.occupancy.known_area_m2())
        # -- decide ----------------------------------------------------------------------------------
        if slam.state is not TrackingState.NOT_INITIALISED and not recovery.active:
            due = not executor.active and t >= turn_until
            periodic = executor.active and policy.redecision_due(
                t, slam.occupancy.known_area_m2, decide_every
            )
            if due and policy.finished:
                stop_reason = policy.stop_reason
                break
            if due or periodic:
                t0 = time.perf_counter()
                with stage("map read (read-back, rebuilds, grid)"):
                    grid = slam.occupancy_map()
                cset, cleared = policy.candidates(
                    grid, pose, plant.obstacles(), plant.clearing_obstacles, rrt.points(t) if rrt else None
                )
                if cleared:
                    plant.clear_costmaps()
                ctx = _context(
                    t, pose, cset.candidates, grid, slam, selector, sel_rng, executor.goal, cfg.parity
                )
                t1 = time.perf_counter()
                choice = Choice(None)
                if cset.candidates:
                    if external:
                        idx = yield ctx
                        if idx is None or not 0 <= idx < len(cset.candidates):
                            raise ValueError(
                                f"action: candidate index {idx!r} outside 0..{len(cset.candidates) - 1}"
                            )
                        choice = Choice(int(idx))
                    else:
                        with stage("selection"):
                            choice = policy.adjust(selector.select(ctx))
                t2 = time.perf_counter()
                cand = policy.commit(
                    t, pose, cset, choice, (t2 - t0) * 1e3, (t2 - t1) * 1e3, slam.occupancy.known_area_m2()
                )
                plant.add_time("decisions", t2 - t0)
                log.note_decision(t, grid, cset, cand, cfg.frontiers.gain_radius_m)
                if cand is None:
                    if periodic:  # the goal under way is given up for nothing: its record closes
                        policy.outcome(Outcome.REPLACED, pose, t, slam.occupancy.known_area_m2())
                    executor.stop()
                    turn_until = t + empty_turn
                    if due and policy.finished:
                        stop_reason = policy.stop_reason
                        break
                elif not policy.kept:  # a re-decision that chose the goal under way keeps it
                    executor.start(
                        cand.path, pose, t, cand.centroid, policy.goal_costmap, policy.goal_map_only
                    )
        # -- control (on the pose after the decision: reading the map refreshes the SLAM estimate) ------
        pose = slam.pose
        v, w = 0.0, 0.0
        if slam.state is TrackingState.NOT_INITIALISED:
            w = 0.3  # look around until the map starts
        elif recovery.active:
            v, w = recovery.command(pose, t, lambda: _keyframe_path(plant, cfg, nav))
        elif executor.active:
            with stage("path follower"):
                cmd = executor.command(pose)
            if isinstance(cmd, Outcome):  # reached
                policy.outcome(Outcome.REACHED, pose, t, slam.occupancy.known_area_m2())
            else:
                v, w = cmd
        elif t < turn_until:  # an empty cycle's or a stuck abort's turn in place
            w = nav.recovery_turn_rate_rps
        lidar_read = plant.step(v, w)
        if rrt is not None and slam.state is not TrackingState.NOT_INITIALISED:
            rrt.step(plant)
        # -- the goal's checks at the lidar rate ------------------------------------------------------
        if lidar_read and executor.active:
            t_n = time.perf_counter()
            out = executor.check(
                plant.t,
                slam.pose,
                slam.occupancy.to_gridmap,  # read only to replan
                plant.lidar_xy,
                plant.obstacles,
                plant.state.collided,
            )
            if out is None and policy.goal_seen(slam.occupancy.to_gridmap):
                executor.stop()
                out = Outcome.SEEN
            if out is not None:
                policy.outcome(out, slam.pose, plant.t, slam.occupancy.known_area_m2())
                if out is Outcome.STUCK:
                    plant.add_contact()
                    turn_until = plant.t + nav.recovery_turn_s
            plant.add_time("planning", time.perf_counter() - t_n)
        with stage("trace"):
            log.measure(plant, executor)
    policy.close(Outcome.UNFINISHED, plant.t, slam.occupancy.known_area_m2())
    return summarise(cfg, world, selector, plant, policy, recovery, log, budget, stop_reason, wall0)


def _context(
    t: float,
    pose: Pose2,
    candidates: list[Candidate],
    grid: GridMap,
    slam: Slam,
    selector: FrontierSelector,
    rng: np.random.Generator,
    last_goal: np.ndarray | None,
    parity: bool,
) -> DecisionContext:
    """The decision's context; the pose graph and landmarks only for selectors that declare the need
    (at the covisibility threshold they ask for)."""
    ctx = DecisionContext(t, pose, candidates, grid, None, last_goal, rng, parity=parity)
    if selector.needs_graph:
        ctx.graph = slam.graph(getattr(selector, "graph_min_shared", None))
        ctx.keyframe_landmarks = slam.keyframe_landmark_lists()
        ctx.landmark_ids, ctx.landmark_xy = slam.landmark_estimates()
    return ctx


def _keyframe_path(plant: Plant, cfg: EpisodeConfig, nav: NavigationConfig) -> PathFollower | None:
    """A path to the keyframe within ``recovery_keyframe_radius_m`` that observed the most landmarks."""
    slam = plant.slam
    poses = slam.keyframe_estimates
    counts = [len(slam.keyframe_landmarks(k)) for k in range(len(poses))]
    target = strongest_keyframe(poses, counts, slam.pose, nav.recovery_keyframe_radius_m)
    if target is None:
        return None
    planner = Planner(build_costmap(slam.occupancy.to_gridmap(), plant.obstacles(), cfg.costmap))
    path = planner.plan((slam.pose.x, slam.pose.y), target)
    return None if path is None else PathFollower(path, cfg.robot, cfg.follower)
