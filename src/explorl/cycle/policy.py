"""The exploration policy: which candidates a decision sees, what a goal's outcome changes, when to stop.

One object for every front end: the simulator episode, the Gymnasium env (both through
``sim.episode``) and the ROS node (``ros.explore_node``), so the rules cannot drift apart:

- **Retry**: a goal given up within ``retry_radius_m`` of where it was sent is excluded (a
  ``retry_exclusion_m`` disc) from the next decision, which is marked ``retry`` (the next best).
- **Blacklist**: ``blacklist_after`` goals within ``blacklist_radius_m`` of each other that failed or
  were reached without their frontier going away blacklist that disc.
- **Final sweep**: when no candidate is left outside the blacklist but reachable ones remain inside
  it, those are offered again (a decision marked ``sweep``); each blacklisted region is swept at most
  ``sweep_retries`` times (a failure there inherits the count), so the sweep ends. A re-decision
  while driving that keeps the goal under way (:attr:`ExplorationPolicy.kept`) is not a new sweep:
  the goal stays on offer and its region's count stays.
- **Stop rule**: ``stop_after_empty`` decision cycles in a row without a candidate end the run:
  ``no_frontiers`` when no reachable frontier remained at all, ``frontiers_exhausted`` when the only
  reachable ones lay in regions whose sweeps were used up (reported, never counted as explored).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from explorl.core.config import _check_positive
from explorl.core.errors import ConfigError
from explorl.core.timing import stage
from explorl.core.types import CellState, Pose2
from explorl.cycle.executor import Outcome
from explorl.cycle.records import DecisionRecord
from explorl.decision.base import Candidate, Choice
from explorl.decision.candidates import CandidateSet, FrontierConfig, find_candidates
from explorl.frontiers.detect import information_gain
from explorl.navigation.costmap import CostmapConfig, build_costmap, window_margin_m
from explorl.navigation.planner import Planner
from explorl.world.gridmap import GridMap, known_window


@dataclass(frozen=True)
class PolicyConfig:
    retry_radius_m: float = 2.0
    """a goal given up within this distance of where it was sent is retried with the next best [m]"""
    retry_exclusion_m: float = 0.3
    """... by excluding this disc around the failed goal from the next decision [m]"""
    blacklist_after: int = 2
    """failures (or visits) of goals within ``blacklist_radius_m`` of each other that blacklist it"""
    blacklist_radius_m: float = 0.75
    sweep_retries: int = 2
    """how often a blacklisted region is offered again once nothing else is left"""
    stop_after_empty: int = 3
    """stop after this many consecutive decision cycles without a candidate"""
    same_goal_m: float = 0.5
    """a fixed-rate re-decision whose goal lies within this of the goal under way keeps that goal and
    its path (explore_lite does not resend the same goal): restarting it replanned the route on every
    decision, and a doorway the lidar layer opens and closes flipped the robot between two routes [m]"""
    redecide_growth_m2: float = 0.1
    """a fixed-rate re-decision is taken only when the known area grew by this much since the last
    decision (ten 0.1 m cells: the map changed at all): on a map that did not change, re-deciding can
    only flip between routes the lidar layer opens and closes (the robot dithered at a doorway until
    the budget ran out) [m^2]"""
    end_when_seen: bool = False
    """end a goal as soon as its frontier has been seen (the information gain at the goal fell below
    the candidate filter's ``min_gain_m2``): the robot does not drive onto what it already mapped"""

    def __post_init__(self) -> None:
        _check_positive(self, "retry_radius_m", "retry_exclusion_m", "blacklist_radius_m")
        if self.stop_after_empty < 1 or self.blacklist_after < 1 or self.sweep_retries < 0:
            raise ConfigError("PolicyConfig: stop_after_empty and blacklist_after >= 1, sweep_retries >= 0")
        if not (self.same_goal_m >= 0 and self.redecide_growth_m2 >= 0):
            raise ConfigError("PolicyConfig: same_goal_m and redecide_growth_m2 must be >= 0")


def redecision_period(configured: float | None, selector: object) -> float | None:
    """The period of re-decisions while driving: ``configured`` when given (0 / None: not given),
    else the selector's own ``decide_every_s`` (a learned model's own cycle); None, blocking
    goals, when neither gives one or the period is infinite."""
    period = configured or getattr(selector, "decide_every_s", None)
    return period if period is not None and math.isfinite(period) else None


@dataclass
class BlacklistEntry:
    x: float
    y: float
    radius: float
    sweeps: int = 0
    """times a goal in this disc was sent by the final sweep"""

    def covers(self, xy: np.ndarray) -> bool:
        return math.hypot(float(xy[0]) - self.x, float(xy[1]) - self.y) <= self.radius


@dataclass
class PolicyStats:
    decisions: int = 0
    goals_sent: int = 0
    reached: int = 0
    aborted: int = 0
    timeouts: int = 0
    retries: int = 0
    sweeps: int = 0
    fallbacks: int = 0
    """decisions where the selector declined every candidate and the nearest was taken"""
    bare_radius: int = 0
    """decisions whose candidates were found with the bare robot radius (boxed in by the map)"""
    empty: int = 0
    blacklisted: int = 0
    redecisions: int = 0
    """decisions taken while a goal was under way (a fixed-rate re-decision)"""
    seen: int = 0
    """goals ended before arrival because their frontier was mapped (``end_when_seen``)"""
    costmap_clearings: int = 0
    bad_messages: int = 0
    finished: bool = False
    stop_reason: str = ""
    abort_reasons: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return dict(vars(self))


BOXED_IN_REACH = 0.5
"""the robot is boxed in when its planner reaches less than this share of the free space it has mapped
(a room sealed by a doorway mapped shut); only then the bare-radius, map-only rebuild is tried. Done
whenever every candidate was unreachable, it sent robots into nooks and chair legs mid-run (the real
aws_house map, explore_lite, seeds 0-9: 570 -> 774 s for the same coverage); done also as the last
resort before a run stops (for a frontier beyond a narrow door), it cost 100-150 s on seeds 0-4."""


def reach_share(grid: GridMap, planner: Planner, pose: Pose2) -> float:
    """The share of ``grid``'s free cells a robot at ``pose`` can reach: ``planner``'s Dijkstra, run
    again from ``pose`` over the whole grid when the one it holds stopped at its goals."""
    if planner.searched_from != (pose.x, pose.y) or not planner.complete:
        planner.from_robot(pose.x, pose.y)
    free = grid.data == CellState.FREE
    n_free = int(np.count_nonzero(free))
    reached = np.count_nonzero(np.isfinite(planner.dist) & free) if planner.searched_from else 0
    return float(reached) / n_free if n_free else 1.0


class ExplorationPolicy:
    """``candidates`` -> (a selector chooses) -> ``commit`` or ``empty``; ``outcome`` when the goal ends.

    ``clustering``/``use_grid``/``origin_filter`` are passed to :func:`find_candidates`; ``escape_m``
    and ``clearing_escape_m`` to the planner (the second after clearing the bumper layer, when every
    candidate was unreachable).
    """

    def __init__(
        self,
        config: PolicyConfig | None = None,
        frontiers: FrontierConfig | None = None,
        costmap: CostmapConfig | None = None,
        clustering: str = "mean_shift",
        use_grid: bool = True,
        origin_filter: bool = False,
        escape_m: float = 0.3,
        clearing_escape_m: float = 0.6,
        parity: bool = False,
    ) -> None:
        self.config = config or PolicyConfig()
        self.frontiers = frontiers or FrontierConfig()
        self.costmap = costmap or CostmapConfig()
        self.clustering, self.use_grid, self.origin_filter = clustering, use_grid, origin_filter
        self.escape_m, self.clearing_escape_m, self.parity = escape_m, clearing_escape_m, parity
        self.stats = PolicyStats()
        self.records: list[DecisionRecord] = []
        self.outcomes: dict[int, tuple[str, float, float]] = {}
        """decision index -> (outcome, travel time [s], newly mapped area [m^2])"""
        self.failures: list[tuple[float, float]] = []
        self.blacklist: list[BlacklistEntry] = []
        self.exclude: list[tuple[float, float, float]] = []
        self.next_kind = "decide"
        self.empty_cycles = 0
        self.exhausted = 0
        """reachable candidates left in regions whose sweeps are used up (last empty decision)"""
        self.goal: Candidate | None = None
        self.sent_from: Pose2 | None = None
        self.under_way: np.ndarray | None = None
        """the goal point the front end drives to: the last committed goal that was sent (not kept)"""
        self.kept = False
        """the last commit chose the goal under way (:meth:`keeps_goal`): the front end keeps following
        it, as it is, instead of sending the new one"""
        self._open: tuple[int, float, float] | None = None
        self._last: tuple[float, float] | None = None
        """(time, known area) of the last decision (the re-decision gate)"""
        self._sweeping = False
        self.goal_costmap = self.costmap
        """the costmap config the last candidates were found on (the bare radius when boxed in); the
        goal executor replans with it"""
        self.goal_map_only = False
        """the last candidates were found on the map alone (no lidar or bumper layer)"""
        self._search: tuple[GridMap, Planner, Pose2] | None = None
        """the candidate search's map window, planner and robot pose, while :meth:`candidates` runs"""
        self.reach_fraction: float | None = None
        """the share of free cells the robot could reach, in the last decision that needed it (the
        boxed-in check); None before"""
        f = self.frontiers
        self.window_margin_m = window_margin_m(self.costmap, max(f.gain_radius_m, f.novelty_radius_m))
        """the decision works on the known part of the map plus this margin (:func:`known_window`)"""

    # -- the decision -----------------------------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.empty_cycles >= self.config.stop_after_empty

    @property
    def stop_reason(self) -> str:
        return "no_frontiers" if self.exhausted == 0 else "frontiers_exhausted"

    def candidates(
        self,
        grid: GridMap,
        pose: Pose2,
        obstacles: np.ndarray | None = None,
        fallback_obstacles: np.ndarray | Callable[[], np.ndarray] | None = None,
        detector_points: np.ndarray | None = None,
    ) -> tuple[CandidateSet, bool]:
        """The decision's candidate set and whether the bumper layer was cleared to get it.

        Blacklisted and excluded centroids are left out; when that leaves nothing, the blacklisted ones
        with sweeps left are offered (the final sweep). When every candidate was unreachable and
        ``fallback_obstacles`` is given (or a function giving them, called only then), the set is
        rebuilt on those with ``clearing_escape_m``
        (move_base's clearing recovery); the caller then drops what only ``obstacles`` held. When
        they are still all unreachable, the robot is boxed in (a doorway whose jambs were mapped a cell
        thick): the set is rebuilt on the map alone with the bare robot radius, without the footprint
        padding, and :attr:`goal_costmap` / :attr:`goal_map_only` tell the executor to plan the goal
        the same way.
        """
        discs = [(b.x, b.y, b.radius) for b in self.blacklist] + self.exclude
        self.goal_costmap, self.goal_map_only = self.costmap, False
        cset = self._find(grid, pose, obstacles, self.escape_m, discs, detector_points)
        cleared = False
        boxed_in = not cset.candidates and not cset.blacklisted and cset.dropped.get("unreachable", 0)
        if boxed_in and fallback_obstacles is not None:
            fallback = fallback_obstacles() if callable(fallback_obstacles) else fallback_obstacles
            cset = self._find(grid, pose, fallback, self.clearing_escape_m, discs, detector_points)
            cleared = True
            self.stats.costmap_clearings += 1
            boxed_in = not cset.candidates and not cset.blacklisted and cset.dropped.get("unreachable", 0)
        if boxed_in and self.costmap.footprint_padding_m > 0 and self._reach_share() < BOXED_IN_REACH:
            # the map alone: lidar hits on a doorway's jambs, binned into cells, close a door the
            # map's cells leave open (move_base's clearing recovery also empties the obstacle layer)
            bare = replace(self.costmap, footprint_padding_m=0.0)
            found = self._find(grid, pose, None, self.clearing_escape_m, discs, detector_points, bare)
            if found.candidates or found.blacklisted:
                cset, self.goal_costmap, self.goal_map_only = found, bare, True
                self.stats.bare_radius += 1
        self._search = None  # the window's map and planner are not kept between decisions
        self.exclude = []
        self._sweeping = False
        self.exhausted = 0
        # the retry exclusion is spent on this decision; only blacklisted regions are swept
        black = [c for c in cset.blacklisted if any(b.covers(c.goal) for b in self.blacklist)]
        if not cset.candidates and black:
            # the goal under way stays on offer: a re-decision that keeps it is not a new sweep
            left = [
                c for c in black if self._sweeps_of(c.goal) < self.config.sweep_retries or self._keeps(c.goal)
            ]
            self.exhausted = len(black) - len(left)
            if left:
                cset.candidates, self._sweeping = left, True
        return cset, cleared

    def _find(
        self,
        grid: GridMap,
        pose: Pose2,
        obstacles: np.ndarray | None,
        escape_m: float,
        discs: list[tuple[float, float, float]],
        detector_points: np.ndarray | None,
        costmap_config: CostmapConfig | None = None,
    ) -> CandidateSet:
        with stage("costmap"):
            # the known part of the map, the robot, the obstacle points and the detectors' points plus a
            # margin of unknown cells: every figure below is the same as on the whole map
            extra = [np.array([[pose.x, pose.y]])]
            extra += [p for p in (obstacles, detector_points) if p is not None and len(p)]
            grid = known_window(grid, self.window_margin_m, np.vstack(extra))
            costmap = build_costmap(grid, obstacles, costmap_config or self.costmap)
        planner = Planner(costmap, escape_m=escape_m)
        self._search = (grid, planner, pose)
        # the Dijkstra from the robot runs to the candidates' goals only
        return find_candidates(
            grid,
            pose,
            costmap,
            planner,
            self.clustering,
            self.frontiers,
            discs,
            detector_points=detector_points,
            use_grid=self.use_grid,
            origin_filter=self.origin_filter,
            search=True,
        )

    def _reach_share(self) -> float:
        """The share of the last search's free cells the robot can reach (:attr:`reach_fraction`)."""
        assert self._search is not None
        self.reach_fraction = reach_share(*self._search)
        return self.reach_fraction

    def adjust(self, choice: Choice) -> Choice:
        """The original's retry bug in parity mode: after an abort it always sends the second best."""
        if (
            self.next_kind == "retry_second"
            and choice.index is not None
            and choice.scores
            and len(choice.scores) > 1
        ):
            return Choice(int(np.argsort(-np.asarray(choice.scores))[1]), choice.scores, choice.overlays)
        return choice

    def commit(
        self,
        t: float,
        pose: Pose2,
        cset: CandidateSet,
        choice: Choice,
        decision_ms: float,
        selector_ms: float,
        known_area_m2: float = 0.0,
    ) -> Candidate | None:
        """Record the decision; the candidate to drive to, or None (an empty cycle)."""
        kind = "sweep" if self._sweeping else self.next_kind
        self.next_kind = "decide"
        self.stats.decisions += 1
        self.stats.redecisions += self._open is not None
        self._last = (t, known_area_m2)
        if choice.index is None and cset.candidates:
            # the selector declined every candidate (explore_lite ignores frontiers under 0.75 m): the
            # run does not stop while a reachable frontier is left, the nearest one is taken
            lengths = [c.path_length for c in cset.candidates]
            choice = Choice(int(np.argmin(lengths)), choice.scores, choice.overlays)
            kind = "fallback"
            self.stats.fallbacks += 1
        if choice.index is None:
            self.kept = False
            self.empty_cycles += 1
            self.stats.empty += 1
            if self.finished:
                self.stats.finished, self.stats.stop_reason = True, self.stop_reason
            self.records.append(
                DecisionRecord(t, pose, len(cset.candidates), None, None, decision_ms, selector_ms, "empty")
            )
            return None
        self.empty_cycles = 0
        cand = cset.candidates[choice.index]
        self.kept = self._keeps(cand.goal)
        if not self.kept:
            self.under_way = np.array(cand.goal, dtype=float)
        if self._sweeping and not self.kept:
            self.stats.sweeps += 1
            for b in self.blacklist:
                if b.covers(cand.goal):
                    b.sweeps += 1
        self.close(Outcome.REPLACED, t, known_area_m2)
        self.records.append(
            DecisionRecord(
                t,
                pose,
                len(cset.candidates),
                choice.index,
                (float(cand.goal[0]), float(cand.goal[1])),
                decision_ms,
                selector_ms,
                kind,
                tuple((float(c.centroid[0]), float(c.centroid[1])) for c in cset.candidates),
                choice.scores,
                tuple(float(c.gain) for c in cset.candidates),
                tuple(float(c.novelty) for c in cset.candidates),
                tuple(float(c.path_length) for c in cset.candidates),
            )
        )
        self._open = (len(self.records) - 1, t, known_area_m2)
        self.goal, self.sent_from = cand, pose
        self.stats.goals_sent += 1
        return cand

    def redecision_due(
        self, t: float, known_area_m2: float | Callable[[], float], period_s: float | None
    ) -> bool:
        """Whether a goal under way is re-decided now: ``period_s`` passed since the last decision and
        the known area grew by ``redecide_growth_m2`` since (None: blocking goals, never). The area may
        be given as a function: it is counted only once the period has passed (the episode asks every
        0.1 s step)."""
        if period_s is None or self.goal is None or self._last is None:
            return False
        t_last, area_last = self._last
        if t - t_last < period_s:
            return False
        area = known_area_m2() if callable(known_area_m2) else known_area_m2
        return area - area_last >= self.config.redecide_growth_m2

    def keeps_goal(self, current: np.ndarray | None, new: np.ndarray) -> bool:
        """Whether a re-decision's goal ``new`` is the goal under way (``current``, within
        ``same_goal_m``): the front end then keeps following it instead of sending it again."""
        if current is None:
            return False
        d = np.asarray(new, float) - np.asarray(current, float)
        return math.hypot(float(d[0]), float(d[1])) <= self.config.same_goal_m

    def _keeps(self, goal: np.ndarray) -> bool:
        """Whether ``goal`` would keep the goal under way (a re-decision while driving)."""
        return self.goal is not None and self.keeps_goal(self.under_way, goal)

    def goal_seen(self, grid: GridMap | Callable[[], GridMap]) -> bool:
        """Whether the goal under way would no longer pass the candidate filter's gain test (its
        frontier was mapped), when ``end_when_seen`` is set; ``grid`` may be a function giving the
        map, called only then."""
        if self.goal is None or not self.config.end_when_seen:
            return False
        if callable(grid):
            grid = grid()
        f = self.frontiers
        gx, gy = float(self.goal.goal[0]), float(self.goal.goal[1])
        ix, iy = grid.world_to_cell(np.array([gx]), np.array([gy]))
        r = math.ceil(f.gain_radius_m / grid.resolution) + 1
        x0, y0 = int(ix[0]) - r, int(iy[0]) - r
        if x0 + 2 * r < 0 or y0 + 2 * r < 0 or x0 >= grid.width or y0 >= grid.height:
            return False
        win = grid.window(x0, y0, x0 + 2 * r + 1, y0 + 2 * r + 1)
        gain = information_gain(win, np.array([[gx, gy]]), f.gain_radius_m)[0]
        return bool(gain < f.min_gain_m2)

    # -- what happened to the goal ------------------------------------------------------------------
    def outcome(self, what: Outcome, pose: Pose2, t: float = 0.0, known_area_m2: float = 0.0) -> None:
        """The goal ended: ``what`` with the robot at ``pose``. Updates retry, blacklist and records."""
        self.close(what, t, known_area_m2)
        cand = self.goal
        self.goal, self.under_way, self.kept = None, None, False
        self.stats.seen += what is Outcome.SEEN and cand is not None
        if cand is None or what in (Outcome.CANCELLED, Outcome.REPLACED, Outcome.UNFINISHED, Outcome.SEEN):
            return
        gx, gy = float(cand.goal[0]), float(cand.goal[1])
        if what is Outcome.REACHED:
            self.stats.reached += 1
        else:
            self.stats.aborted += 1
            self.stats.abort_reasons[what.value] = self.stats.abort_reasons.get(what.value, 0) + 1
            if what is Outcome.TIMEOUT:
                self.stats.timeouts += 1
            if self.sent_from is not None and pose.distance_to(self.sent_from) <= self.config.retry_radius_m:
                self.exclude = [(gx, gy, self.config.retry_exclusion_m)]
                self.next_kind = "retry_second" if self.parity else "retry"
                self.stats.retries += 1
        # a reached goal counts too: a frontier that survives two visits cannot be observed from there
        self._note_failure(gx, gy)

    def close(self, what: Outcome, t: float, known_area_m2: float) -> None:
        """Close the open decision's record (travel time, newly mapped area)."""
        if self._open is not None:
            i, t_sent, area = self._open
            label = "aborted" if what.failed else what.value  # the recorded vocabulary of docs/records.md
            self.outcomes[i] = (label, t - t_sent, known_area_m2 - area)
            self._open = None

    def _note_failure(self, gx: float, gy: float) -> None:
        r = self.config.blacklist_radius_m
        near = [f for f in self.failures if math.hypot(f[0] - gx, f[1] - gy) <= r]
        self.failures.append((gx, gy))
        if len(near) + 1 >= self.config.blacklist_after:
            self.blacklist.append(BlacklistEntry(gx, gy, r, self._sweeps_of(np.array([gx, gy]))))
            self.stats.blacklisted += 1

    def _sweeps_of(self, xy: np.ndarray) -> int:
        return max((b.sweeps for b in self.blacklist if b.covers(xy)), default=0)
