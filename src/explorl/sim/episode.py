"""The exploration episode: decide, drive until the goal is reached or aborted, decide again.

Every 0.1 s step: the path follower commands the robot, odometry and the SLAM advance (the SLAM reads
the camera and the depth fan when it needs them). Twice a second the lidar is read into the costmap
and the goal is checked (blocked path, progress); once a second coverage is measured against the
ground truth (evaluation only; no selector sees it). An episode ends when no valid candidate remains
for ``stop_after_empty`` consecutive decision cycles (each empty cycle turns in place for
``empty_turn_s`` to look around), or when the simulated-time budget runs out.

``run_episode(EpisodeConfig(...)) -> EpisodeResult`` is the API the CLI, the experiment runner, the
Gymnasium env and the ROS bridge build on.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Generator
from dataclasses import asdict
from typing import Any

import numba as nb
import numpy as np

from explorl.core.config import SlamConfig
from explorl.core.rng import make_rng
from explorl.core.types import Pose2, compose_poses, wrap_angle
from explorl.decision.base import DecisionContext, FrontierSelector
from explorl.decision.candidates import CandidateSet, find_candidates
from explorl.decision.heuristics import make_selector
from explorl.frontiers.rrt import RrtDetector
from explorl.navigation.costmap import build_costmap
from explorl.navigation.follower import PathFollower
from explorl.navigation.planner import Planner
from explorl.robot.kinematics import DiffDriveRobot
from explorl.robot.odometry import Odometry
from explorl.sensors.suite import SensorSuite
from explorl.sim.drive import LiveSensors
from explorl.sim.episode_config import DEFAULT_BUDGETS_S, EpisodeConfig, NavigationConfig
from explorl.sim.episode_records import (
    DecisionRecord,
    EpisodeResult,
    Frame,
    decision_rows,
)
from explorl.sim.slam_drive import make_slam
from explorl.slam.metrics import ate, map_accuracy
from explorl.slam.system import Slam, TrackingState
from explorl.world.registry import load_world
from explorl.world.world import World

# the episode's types live in episode_config / episode_records; importing them from here keeps working
__all__ = [
    "DEFAULT_BUDGETS_S",
    "DecisionRecord",
    "EpisodeConfig",
    "EpisodeResult",
    "Frame",
    "NavigationConfig",
    "decision_rows",
    "episode_steps",
    "run_episode",
]


class _Timers:
    def __init__(self) -> None:
        self.t: dict[str, float] = {}

    def add(self, key: str, dt: float) -> None:
        self.t[key] = self.t.get(key, 0.0) + dt


def _first_time(ts: np.ndarray, cov: np.ndarray, level: float) -> float | None:
    idx = np.nonzero(cov >= level)[0]
    return float(ts[idx[0]]) if len(idx) else None


def run_episode(
    config: EpisodeConfig | None = None,
    *,
    world: World | None = None,
    selector: FrontierSelector | None = None,
    on_frame: Callable[[Frame], None] | None = None,
    frame_every_s: float = 5.0,
    on_progress: Callable[[float, float], None] | None = None,
    workspace: str | None = None,
) -> EpisodeResult:
    """Run one exploration episode; ``on_frame`` gets a :class:`Frame` every ``frame_every_s``,
    ``on_progress(t, coverage)`` once per simulated second."""
    steps = episode_steps(
        config,
        world=world,
        selector=selector,
        on_frame=on_frame,
        frame_every_s=frame_every_s,
        on_progress=on_progress,
        workspace=workspace,
    )
    try:
        next(steps)  # the selector decides inside: the generator never yields
    except StopIteration as done:
        result: EpisodeResult = done.value
        return result
    raise AssertionError("episode_steps yielded without external=True")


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
) -> Generator[DecisionContext, int | None, EpisodeResult]:
    """The episode as a generator; with ``external`` it yields the :class:`DecisionContext` of every
    decision that has candidates and takes the chosen candidate index through ``send`` (the Gymnasium
    env's step). ``selector`` still supplies the clustering and whether the graph is needed; its
    ``select`` is not called. The generator's return value is the :class:`EpisodeResult`."""
    cfg = config or EpisodeConfig()
    wall0 = time.perf_counter()
    timers = _Timers()
    if world is None:
        world = (
            load_world(cfg.world, seed=cfg.seed, workspace=workspace)
            if workspace
            else load_world(cfg.world, seed=cfg.seed)
        )
    selector = selector or make_selector(cfg.selector)
    budget = cfg.budget_for(world.name)
    dt = cfg.sim.dt_s
    nav = cfg.navigation

    suite = SensorSuite(world, cfg.sensors)
    robot = DiffDriveRobot(cfg.robot, world.clearance_at, world.spawn)
    odom = Odometry(cfg.odometry, world.spawn, make_rng(cfg.seed, "odometry"))
    feed = LiveSensors(suite, make_rng(cfg.seed, "sensors"))
    slam_cfg = cfg.slam if cfg.slam.perfect == cfg.perfect_slam else _with_perfect(cfg.slam, cfg.perfect_slam)
    slam = make_slam(world, slam_cfg, odometry=cfg.odometry, sensors=cfg.sensors)
    slam.start(odom.pose, world.spawn)
    sel_rng = make_rng(cfg.seed, "selector")
    rrts = []
    if "rrt" in cfg.detectors:
        start_xy = (0.0, 0.0)  # the map frame's origin is the start pose
        rrts = [
            RrtDetector(
                "global", start_xy, make_rng(cfg.seed, "rrt", "global"), iterations=cfg.rrt_iterations
            ),
            RrtDetector("local", start_xy, make_rng(cfg.seed, "rrt", "local"), iterations=cfg.rrt_iterations),
        ]
    rrt_hits: list[tuple[float, np.ndarray]] = []
    last_rrt_t = -math.inf

    # coverage: ground-truth free cells reachable from the start, looked up in the estimated grid
    reach = world.reachable_free(0.0)
    ry, rx = np.nonzero(reach)
    wx, wy = world.truth.cell_to_world(rx, ry)
    inv = world.spawn.inverse().as_array()
    mxy = compose_poses(inv, np.column_stack([wx, wy, np.zeros_like(wx)]))
    grid0 = slam.occupancy.to_gridmap()
    cix, ciy = grid0.world_to_cell(mxy[:, 0], mxy[:, 1])
    cin = grid0.in_bounds(cix, ciy)
    cix, ciy = cix[cin], ciy[cin]
    n_reach = max(len(rx), 1)

    def coverage_now() -> float:
        return _count_known(slam.occupancy.to_gridmap().data, ciy, cix) / n_reach

    follower: PathFollower | None = None
    goal_sent_at: Pose2 | None = None
    goal_sent_t = 0.0
    best_remaining = math.inf
    progress_t = 0.0
    last_replan_t = 0.0
    last_decision_t = -math.inf
    exclude: list[tuple[float, float, float]] = []
    failures: list[tuple[float, float]] = []
    blacklist: list[tuple[float, float, float]] = []
    empty_cycles = 0
    turn_until = -math.inf
    stuck_since: float | None = None
    lidar_xy = np.zeros((0, 2))
    contacts: list[tuple[float, float]] = []

    def obstacles() -> np.ndarray:
        return np.vstack([lidar_xy, np.array(contacts).reshape(-1, 2)]) if contacts else lidar_xy

    last_lidar_t = -math.inf
    decisions: list[DecisionRecord] = []
    aborts = 0
    recovery: dict[str, Any] | None = None
    rec_follower: PathFollower | None = None
    recoveries = 0
    recovered = 0
    clearings_used = [0]
    last_recovery_odo = -math.inf
    next_kind = "decide"
    abort_reasons: dict[str, int] = {}
    outcomes: dict[int, tuple[str, float, float]] = {}
    """decision index -> (outcome, travel time [s], newly mapped area [m^2])"""
    pending: list[float] = []
    reached_goals = 0
    cov_t: list[float] = []
    cov_v: list[float] = []
    traj_true: list[np.ndarray] = []
    traj_est: list[np.ndarray] = []
    last_cset: CandidateSet | None = None
    stop_reason = "budget"
    t = 0.0
    n_steps = round(budget / dt)
    next_cov_k = 0
    next_frame_t = 0.0
    cov_every = max(1, round(cfg.coverage_every_s / dt))
    lidar_every = nav.lidar_interval_s

    def decide(kind: str) -> Generator[DecisionContext, int | None, None]:
        nonlocal follower, goal_sent_at, goal_sent_t, best_remaining, progress_t, last_replan_t
        nonlocal empty_cycles, turn_until, last_cset, last_decision_t, stop_reason, exclude, stuck_since
        t0 = time.perf_counter()
        stuck_since = None
        pose = slam.pose
        nonlocal contacts
        grid = slam.occupancy_map()
        window = [p for tp, p in rrt_hits if tp >= t - cfg.detector_window_s]

        def candidates_on(obstacle_xy: np.ndarray, escape_m: float) -> CandidateSet:
            costmap = build_costmap(grid, obstacle_xy, cfg.costmap)
            planner = Planner(costmap, escape_m=escape_m)
            planner.from_robot(pose.x, pose.y)
            return find_candidates(
                grid,
                pose,
                costmap,
                planner,
                selector.clustering,
                cfg.frontiers,
                blacklist + exclude,
                detector_points=np.vstack(window) if window else None,
                use_grid="grid" in cfg.detectors or selector.clustering == "components",
                origin_filter=cfg.parity,
            )

        cset = candidates_on(obstacles(), nav.escape_m)
        if not cset.candidates and cset.dropped.get("unreachable", 0):
            # boxed in by its own costmap: clear the bumper layer and allow a longer escape through the
            # inflation (move_base's clearing recovery)
            contacts = []
            cset = candidates_on(lidar_xy, nav.clearing_escape_m)
            clearings_used[0] += 1
        exclude = []
        last_cset = cset
        needs_graph = getattr(selector, "needs_graph", False)
        ctx = DecisionContext(
            t,
            pose,
            cset.candidates,
            grid,
            slam.graph() if needs_graph else None,
            None if follower is None else follower.goal,
            sel_rng,
        )
        if needs_graph:
            ctx.keyframe_landmarks = slam.keyframe_landmark_lists()
            ctx.landmark_ids, ctx.landmark_xy = slam.landmark_estimates()
        t1 = time.perf_counter()
        idx: int | None = None
        if cset.candidates:
            if external:
                idx = yield ctx
                if idx is None or not 0 <= idx < len(cset.candidates):
                    raise ValueError(f"action: candidate index {idx!r} outside 0..{len(cset.candidates) - 1}")
            else:
                idx = selector.select(ctx)
        if (
            kind == "retry_second"
            and idx is not None
            and ctx.utilities is not None
            and len(ctx.utilities) > 1
        ):
            # the original's bug: after an abort it always sends the second-best centroid
            idx = int(np.argsort(-np.asarray(ctx.utilities))[1])
        t2 = time.perf_counter()
        last_decision_t = t
        if idx is None:
            follower = None
            empty_cycles += 1
            turn_until = t + cfg.empty_turn_s
            decisions.append(
                DecisionRecord(
                    t, pose, len(cset.candidates), None, None, (t2 - t0) * 1e3, (t2 - t1) * 1e3, "empty"
                )
            )
            timers.add("decisions", t2 - t0)
            return
        empty_cycles = 0
        cand = cset.candidates[idx]
        follower = PathFollower(cand.path, cfg.robot, cfg.follower)
        goal_sent_at, goal_sent_t = pose, t
        best_remaining, progress_t, last_replan_t = follower.remaining_m(), t, t
        decisions.append(
            DecisionRecord(
                t,
                pose,
                len(cset.candidates),
                idx,
                (float(cand.position[0]), float(cand.position[1])),
                (t2 - t0) * 1e3,
                (t2 - t1) * 1e3,
                kind,
                tuple((float(c.position[0]), float(c.position[1])) for c in cset.candidates),
                None if ctx.utilities is None else tuple(float(u) for u in ctx.utilities),
                tuple(float(c.gain) for c in cset.candidates),
                tuple(float(c.novelty) for c in cset.candidates),
                tuple(float(c.path_length) for c in cset.candidates),
            )
        )
        open_outcome(len(decisions) - 1)
        timers.add("decisions", t2 - t0)

    def known_area() -> float:
        g = slam.occupancy.to_gridmap()
        return float(np.count_nonzero(g.data != -1)) * g.resolution**2

    def open_outcome(i: int) -> None:
        close_outcome("replaced")
        pending[:] = [i, t, known_area()]

    def close_outcome(what: str) -> None:
        if pending:
            i, t_sent, area = pending
            outcomes[int(i)] = (what, t - float(t_sent), known_area() - float(area))
            pending.clear()

    def _note_failure(gx: float, gy: float) -> None:
        near = [f for f in failures if math.hypot(f[0] - gx, f[1] - gy) <= nav.blacklist_radius_m]
        failures.append((gx, gy))
        if len(near) + 1 >= nav.blacklist_after:
            blacklist.append((gx, gy, nav.blacklist_radius_m))

    def abort(reason: str) -> Generator[DecisionContext, int | None, None]:
        """Give up the goal; within ``retry_radius_m`` of where it was sent, try the next best at once.

        After getting stuck against an obstacle the robot first turns in place for ``recovery_turn_s``
        (it can always drive away from what it touches once it faces elsewhere)."""
        nonlocal follower, exclude, aborts, turn_until, next_kind
        assert follower is not None and goal_sent_at is not None
        aborts += 1
        abort_reasons[reason] = abort_reasons.get(reason, 0) + 1
        close_outcome("aborted")
        stuck = reason == "stuck"
        gx, gy = float(follower.goal[0]), float(follower.goal[1])
        _note_failure(gx, gy)
        moved = slam.pose.distance_to(goal_sent_at)
        follower = None
        if moved <= nav.retry_radius_m:
            exclude = [(gx, gy, 0.3)]
            next_kind = "retry"
            if cfg.parity:
                next_kind = "retry_second"
        if stuck:
            # the bumper layer: what the robot ran into becomes an obstacle for every later plan
            p = slam.pose
            reach = cfg.robot.radius_m + 0.05
            contacts.append((p.x + reach * math.cos(p.yaw), p.y + reach * math.sin(p.yaw)))
            turn_until = t + nav.recovery_turn_s
        else:
            yield from decide(next_kind)
            next_kind = "decide"

    k = 0
    for k in range(n_steps):
        # -- SLAM-lost recovery (the original's): cancel, turn 180°, go to a strong nearby keyframe --
        if cfg.lost_recovery:
            grace = robot.state.odometer_m - last_recovery_odo < nav.recovery_grace_m
            if recovery is None and slam.state is TrackingState.LOST and not grace:
                follower = None
                close_outcome("cancelled")
                last_recovery_odo = robot.state.odometer_m
                recoveries += 1
                recovery = {"phase": "turn", "yaw": slam.pose.yaw, "turned": 0.0, "t0": t}
            elif recovery is not None and slam.state is TrackingState.OK:
                recovery = None
                rec_follower = None
                recovered += 1
        # -- decide ----------------------------------------------------------------------------------
        if slam.state is not TrackingState.NOT_INITIALISED and recovery is None:
            if follower is None and t >= turn_until:
                if empty_cycles >= cfg.stop_after_empty:
                    stop_reason = "no_frontiers"
                    break
                yield from decide(next_kind)
                next_kind = "decide"
                if follower is None and empty_cycles >= cfg.stop_after_empty:
                    stop_reason = "no_frontiers"
                    break
            elif (
                follower is not None
                and cfg.decide_every_s is not None
                and t - last_decision_t >= cfg.decide_every_s
            ):
                yield from decide("decide")
        # -- control ---------------------------------------------------------------------------------
        pose = slam.pose
        if slam.state is TrackingState.NOT_INITIALISED:
            v, w = 0.0, 0.3  # look around until the map starts
        elif recovery is not None:
            v, w = 0.0, 0.0
            if recovery["phase"] == "turn":
                recovery["turned"] += abs(wrap_angle(pose.yaw - recovery["yaw"]))
                recovery["yaw"] = pose.yaw
                if recovery["turned"] < math.pi:
                    v, w = 0.0, nav.recovery_turn_rate_rps
                else:
                    recovery["phase"] = "goto"
                    rec_follower = _keyframe_goal(slam, obstacles(), cfg, nav)
                    recovery["t0"] = t
                    if rec_follower is None:
                        recovery = None  # nothing to go back to: explore on, on odometry
            if recovery is not None and recovery["phase"] == "goto":
                if rec_follower is None or rec_follower.reached(pose) or t - recovery["t0"] > 30.0:
                    recovery = None
                    rec_follower = None
                else:
                    v, w = rec_follower.command(pose)
        elif follower is not None:
            if follower.reached(pose):
                # a reached goal counts towards blacklisting its region too: a frontier that survives
                # two visits cannot be observed from there (the stop rule stays well defined)
                _note_failure(float(follower.goal[0]), float(follower.goal[1]))
                close_outcome("reached")
                follower = None
                reached_goals += 1
                v, w = 0.0, 0.0
            else:
                v, w = follower.command(pose)
        elif t < turn_until:
            v, w = 0.0, 0.3
        else:
            v, w = 0.0, 0.0
        t_s = time.perf_counter()
        state = robot.step(v, w, dt)
        o = odom.update(state.pose)
        t = (k + 1) * dt
        feed.move(state.pose, state.w)
        t_m = time.perf_counter()
        timers.add("robot", t_m - t_s)
        slam.step(t, o, feed, truth=state.pose)
        timers.add("slam", time.perf_counter() - t_m)
        if (
            rrts
            and slam.state is not TrackingState.NOT_INITIALISED
            and t - last_rrt_t >= cfg.rrt_period_s - 1e-9
        ):
            last_rrt_t = t
            t_r = time.perf_counter()
            g_now = slam.occupancy.to_gridmap()
            for det in rrts:
                found = det.step(g_now, (slam.pose.x, slam.pose.y))
                if len(found):
                    rrt_hits.append((t, found))
            while rrt_hits and rrt_hits[0][0] < t - cfg.detector_window_s:
                rrt_hits.pop(0)
            timers.add("rrt", time.perf_counter() - t_r)
        # -- navigation checks -----------------------------------------------------------------------
        if t - last_lidar_t >= lidar_every - 1e-9:
            t_l = time.perf_counter()
            scan = feed.lidar_scan()
            p = slam.pose
            a = p.yaw + scan.angles[scan.hit]
            r = scan.ranges[scan.hit]
            lidar_xy = np.column_stack([p.x + r * np.cos(a), p.y + r * np.sin(a)])
            last_lidar_t = t
            timers.add("lidar", time.perf_counter() - t_l)
            if follower is not None:
                t_n = time.perf_counter()
                if state.collided:
                    stuck_since = t if stuck_since is None else stuck_since
                else:
                    stuck_since = None
                rem = follower.remaining_m()
                if rem < best_remaining - nav.progress_m:
                    best_remaining, progress_t = rem, t
                blocked = follower.blocked_by(lidar_xy, nav.block_clearance_m)
                if blocked or t - last_replan_t >= nav.replan_period_s:
                    grid = slam.occupancy.to_gridmap()
                    planner = Planner(build_costmap(grid, obstacles(), cfg.costmap))
                    goal = follower.goal
                    path = planner.plan((slam.pose.x, slam.pose.y), (float(goal[0]), float(goal[1])))
                    last_replan_t = t
                    if path is None:
                        timers.add("planning", time.perf_counter() - t_n)
                        yield from abort("no_path")
                        t_n = time.perf_counter()
                    else:
                        follower = PathFollower(path, cfg.robot, cfg.follower)
                        best_remaining = min(best_remaining, follower.remaining_m())
                stuck = stuck_since is not None and t - stuck_since >= nav.stuck_timeout_s
                if follower is not None and (stuck or t - progress_t >= nav.progress_timeout_s):
                    timers.add("planning", time.perf_counter() - t_n)
                    yield from abort("stuck" if stuck else "no_progress")
                    t_n = time.perf_counter()
                timers.add("planning", time.perf_counter() - t_n)
        # -- measure ---------------------------------------------------------------------------------
        if k >= next_cov_k:
            t_c = time.perf_counter()
            cov = coverage_now()
            cov_t.append(t)
            cov_v.append(cov)
            traj_true.append(state.pose.as_array())
            traj_est.append(slam.pose.as_array())
            next_cov_k = k + cov_every
            timers.add("coverage", time.perf_counter() - t_c)
            if on_progress is not None:
                on_progress(t, cov)
        if on_frame is not None and t >= next_frame_t:
            next_frame_t = t + frame_every_s
            cs = last_cset
            on_frame(
                Frame(
                    t,
                    state.pose,
                    slam.pose,
                    slam.occupancy.to_gridmap(),
                    cs.frontier_xy if cs is not None else np.zeros((0, 2)),
                    cs.candidates if cs is not None else [],
                    None if follower is None else follower.goal.copy(),
                    None if follower is None else follower.path,
                    slam.keyframe_estimates.copy(),
                    cov_v[-1] if cov_v else 0.0,
                    slam.state.value,
                )
            )

    end_t = t
    close_outcome("unfinished")
    cov = coverage_now()
    if not cov_t or cov_t[-1] != end_t:
        cov_t.append(end_t)
        cov_v.append(cov)
        traj_true.append(robot.pose.as_array())
        traj_est.append(slam.pose.as_array())
    grid = slam.occupancy_map()
    wall = time.perf_counter() - wall0
    est_kf = slam.keyframe_poses()
    truth_kf = slam.keyframe_truth()
    ts, cs_arr = np.array(cov_t), np.array(cov_v)
    acc = map_accuracy(grid, world.truth, world.spawn)
    dms = np.array([d.decision_ms for d in decisions]) if decisions else np.zeros(0)
    finished = stop_reason == "no_frontiers"
    metrics: dict[str, Any] = {
        "world": world.name,
        "selector": selector.name,
        "seed": cfg.seed,
        "slam": "perfect" if slam.config.perfect else "slam",
        "budget": budget,
        "stop_reason": stop_reason,
        "exploration_time": end_t if finished else budget,
        "completed": bool(finished and cov >= cfg.coverage_threshold),
        "coverage": cov,
        "t90": _first_time(ts, cs_arr, 0.90),
        "t95": _first_time(ts, cs_arr, 0.95),
        "t99": _first_time(ts, cs_arr, 0.99),
        "path_length": robot.state.odometer_m,
        "map_iou": {"free": acc.free_iou, "occupied": acc.occupied_iou},
        "ate": ate(est_kf, truth_kf, world.spawn) if truth_kf is not None and len(est_kf) else None,
        "loop_closures": slam.loop_closures,
        "tracking_lost": sum(e.kind == "lost" for e in slam.events),
        "keyframes": slam.n_keyframes,
        "decisions": len(decisions),
        "goals_reached": reached_goals,
        "aborts": aborts,
        "recoveries": recoveries,
        "costmap_clearings": clearings_used[0],
        "recovered": recovered,
        "abort_reasons": abort_reasons,
        "decision_ms_median": float(np.median(dms)) if len(dms) else None,
        "decision_ms_p95": float(np.percentile(dms, 95)) if len(dms) else None,
        "wall_time": wall,
        "real_time_factor": end_t / wall if wall > 0 else None,
        "wall_breakdown": {k2: round(v2, 4) for k2, v2 in timers.t.items()},
        "coverage_curve": {"t": [round(x, 2) for x in cov_t], "coverage": [round(x, 5) for x in cov_v]},
        "config": asdict(cfg),
    }
    return EpisodeResult(
        metrics,
        ts,
        cs_arr,
        np.array(traj_true),
        np.array(traj_est),
        grid,
        decisions,
        outcomes,
        world,
        slam,
        cfg,
    )


def _keyframe_goal(
    slam: Slam, obstacles: np.ndarray, cfg: EpisodeConfig, nav: NavigationConfig
) -> PathFollower | None:
    """A path to the keyframe within ``recovery_keyframe_radius_m`` that observed the most landmarks."""
    poses = slam.keyframe_estimates
    if len(poses) == 0:
        return None
    p = slam.pose
    near = np.nonzero(np.hypot(poses[:, 0] - p.x, poses[:, 1] - p.y) <= nav.recovery_keyframe_radius_m)[0]
    if len(near) == 0:
        return None
    counts = [len(slam.keyframe_landmarks(int(k))) for k in near]
    best = int(near[int(np.argmax(counts))])
    planner = Planner(build_costmap(slam.occupancy.to_gridmap(), obstacles, cfg.costmap))
    path = planner.plan((p.x, p.y), (float(poses[best, 0]), float(poses[best, 1])))
    return None if path is None else PathFollower(path, cfg.robot, cfg.follower)


@nb.njit(cache=True, nogil=True)
def _count_known(data: np.ndarray, iy: np.ndarray, ix: np.ndarray) -> int:
    n = 0
    for k in range(iy.shape[0]):
        if data[iy[k], ix[k]] != -1:
            n += 1
    return n


def _with_perfect(cfg: SlamConfig, perfect: bool) -> SlamConfig:
    from dataclasses import replace

    return replace(cfg, perfect=perfect)
