"""``explorl/FrontierExploration-v2``: the exploration simulator as a Gymnasium environment.

One step is one frontier decision: the simulator runs (robot, odometry, SLAM, mapping, planning)
until a decision with at least one valid candidate comes up, the agent picks a candidate, and the
robot drives there (or gives up on it) until the next such decision.

    import gymnasium as gym
    import explorl  # after gymnasium: registers the id (as does importing this module)
    env = gym.make("explorl/FrontierExploration-v2", worlds=("house",), world_seeds=(0, 999))
"""

from __future__ import annotations

import math
from collections.abc import Generator, Sequence
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from explorl.core.errors import ConfigError
from explorl.core.types import CellState
from explorl.decision.base import Candidate, Choice, DecisionContext
from explorl.rl.features import EXPLORE_LITE_POTENTIAL_SCALE, FEATURES, candidate_features
from explorl.sim.episode import EpisodeConfig, EpisodeResult, episode_steps
from explorl.sim.episode_metrics import STOPPED_BY_ITSELF

CANDIDATE_FEATURES = ("valid", *FEATURES)
"""per-slot features of the observation, each scaled to [0, 1] (see :data:`FEATURE_SCALES`)"""
GLOBAL_FEATURES = ("time", "known_area", "candidates", "decisions")

ENV_ID = "explorl/FrontierExploration-v2"  # the same as explorl.ENV_ID
"""v1 (issue 14): size, isolation, detour and explore_lite's cost per slot, 16 slots, the reward in
simulated minutes with area as potential-based shaping; v0 had 7 features, 10 slots and
``0.1 x area - 0.02 x seconds``"""


RESET_OPTIONS = frozenset({"world", "episode_seed", "start"})
"""the keys ``reset(options=...)`` takes; any other is refused"""


@dataclass(frozen=True)
class EnvConfig:
    k_max: int = 16
    """action slots: the ``k_max`` nearest candidates (by planned path length)"""
    candidates: str = "components"
    """the candidate set the agent chooses from: 'mean_shift', 'components' or 'union'
    (:data:`explorl.decision.candidates.CANDIDATE_SETS`)"""
    reward_unit_s: float = 60.0
    """reward -1 per this many simulated seconds: the undiscounted return is minus the exploration
    time (in minutes; an unfinished episode counts to its budget), the metric itself"""
    shaping_per_m2: float = 0.05
    """potential-based shaping: potential = this x known area [m^2], 0 at the episode's end, so the
    shaped return differs from the unshaped one by a constant (the start's potential) and the best
    policy is the same (Ng et al. 1999, undiscounted)"""
    distance_scale_m: float = 50.0
    size_scale_m: float = 20.0
    gain_scale_m2: float = math.pi
    """the gain of a candidate surrounded by unknown (the 1 m disc)"""
    isolation_scale_m: float = 20.0
    detour_scale_m: float = 20.0
    visits_scale: float = 3.0
    area_scale_m2: float = 500.0
    visit_radius_m: float = 1.0
    time_scale_s: float = 1800.0
    dopt: bool = False
    """compute the ExplORB rate score of every candidate for the ``dopt`` feature (~10 ms a step and
    the pose graph; off: the feature is 0)"""

    def __post_init__(self) -> None:
        from explorl.decision.candidates import CANDIDATE_SETS

        if self.k_max < 1:
            raise ConfigError(f"EnvConfig.k_max: must be >= 1, got {self.k_max}")
        if self.candidates not in CANDIDATE_SETS:
            raise ConfigError(
                f"EnvConfig.candidates: {self.candidates!r} is not one of {', '.join(CANDIDATE_SETS)}"
            )
        if self.reward_unit_s <= 0:
            raise ConfigError(f"EnvConfig.reward_unit_s: must be > 0, got {self.reward_unit_s}")

    def feature_scales(self) -> tuple[np.ndarray, np.ndarray]:
        """(offset, scale) per :data:`FEATURES`: observed = clip((raw + offset) / scale, 0, 1)."""
        el_off = self.size_scale_m
        scale = {
            "path_distance": self.distance_scale_m,
            "size": self.size_scale_m,
            "gain": self.gain_scale_m2,
            "novelty": 1.0,
            "heading_change": math.pi,
            "arrival_turn": math.pi,
            "visits": self.visits_scale,
            "isolation": self.isolation_scale_m,
            "detour": self.detour_scale_m,
            "explore_lite_cost": EXPLORE_LITE_POTENTIAL_SCALE * self.distance_scale_m + el_off,
            "gain_rate": self.gain_scale_m2,
            "dopt": 1.0,
        }
        off = np.array([el_off if f == "explore_lite_cost" else 0.0 for f in FEATURES])
        return off, np.array([scale[f] for f in FEATURES])


class _AgentSelector:
    """Stands in for a selector inside the episode: the env decides (``episode_steps(external=True)``)."""

    name = "agent"

    def __init__(self, needs_graph: bool, clustering: str) -> None:
        self.needs_graph = needs_graph
        self.clustering = clustering

    def select(self, ctx: DecisionContext) -> Choice:  # pragma: no cover - never called
        raise AssertionError("the environment decides")


class FrontierExplorationEnv(gym.Env[np.ndarray, np.int64]):
    """Choose the next frontier for an exploring robot with SLAM.

    ## Description
    A differential-drive robot with a landmark camera, a depth fan and a lidar explores an unknown
    world (a generated house, office, bookstore or maze, or the AWS house and bookstore layouts)
    while a graph SLAM maps it. Whenever the robot needs a new goal, the frontier candidates of the
    estimated map are offered; the agent picks one and the robot plans and drives there.

    ## Action Space
    ``Discrete(k_max)``: slot k is the k-th nearest candidate by planned path length. Slots beyond the
    number of candidates are invalid: ``info["action_mask"]`` and :meth:`action_masks` say which are
    valid (for masking agents); an invalid action is taken as ``action % n_valid`` and reported in
    ``info["invalid_action"]``.

    ## Observation Space
    ``Box(0, 1, (k_max * 13 + 4,), float32)``: for every slot, in ``CANDIDATE_FEATURES`` order, the
    valid flag and :data:`explorl.rl.features.FEATURES` scaled by :meth:`EnvConfig.feature_scales`
    (path distance / 50 m, frontier size / 20 m, information gain / (pi m^2), novelty, heading
    change / pi, arrival turn / pi, earlier goals within 1 m / 3, isolation / 20 m, detour / 20 m,
    explore_lite's cost ``(3 d - size + 20 m) / 170 m``, gain per metre of path / (pi m^2 / m),
    ExplORB's D-opt rate score over the decision's largest (when ``dopt``), each clipped to [0, 1];
    invalid slots are zeros); then ``GLOBAL_FEATURES``: time / 1800 s, known area / 500 m^2,
    candidates / k_max, decisions / 100. Everything is relative to the robot's estimated pose;
    nothing reads the ground truth.

    ## Rewards
    ``-(simulated seconds) / reward_unit_s`` between two decisions, plus the potential-based shaping
    ``shaping_per_m2 * (known area after - known area before)``, with the potential 0 at the end.
    Undiscounted, the return is minus the exploration time in minutes (the budget when the episode is
    truncated) minus the start's potential: the metric the benches report, so the best policy for
    the return is the fastest explorer, and the shaping only makes mapped area an early signal.

    ## Starting State
    The robot at the world's start pose with an empty map; ``reset(seed=...)`` draws the world (one of
    ``worlds``, a generator with a seed in ``world_seeds`` or a fixed layout) and the episode seed.
    ``options``: ``world`` (a spec), ``episode_seed``, ``start`` ((x, y) or (x, y, yaw) in the world's
    frame; default ``episode.start``, else the world's own: a map file's default start).

    ## Episode End
    Terminated when the policy stops (no reachable frontier left, or only ones that failed through
    every retry and sweep); truncated when the simulated-time budget runs out (900 s aws_house, 1800 s
    aws_bookstore, else 12 s per m^2 of reachable free space, or ``episode.budget_s``).

    ## Arguments
    ``worlds``: world specs; a generator name (``house``, ``office``, ``bookstore``, ``maze``) is
    combined with a seed drawn from ``world_seeds`` (inclusive range), other specs are used as is.
    ``episode``: the :class:`EpisodeConfig` behind every episode (its world and seed are replaced).
    ``config``: :class:`EnvConfig`. ``render_mode``: ``"rgb_array"`` renders the estimated map.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (gymnasium's convention)

    def __init__(
        self,
        worlds: Sequence[str] = ("house",),
        world_seeds: tuple[int, int] = (0, 999),
        episode: EpisodeConfig | None = None,
        config: EnvConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        if not worlds:
            raise ConfigError("worlds: give at least one world spec")
        if world_seeds[0] > world_seeds[1]:
            raise ConfigError(f"world_seeds: empty range {world_seeds}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode: {render_mode!r} is not 'rgb_array'")
        self.worlds = tuple(worlds)
        self.world_seeds = world_seeds
        self.episode = episode or EpisodeConfig()
        self.config = config or EnvConfig()
        self.render_mode = render_mode
        k, f, g = self.config.k_max, len(CANDIDATE_FEATURES), len(GLOBAL_FEATURES)
        self.action_space = spaces.Discrete(k)
        self._obs_dim = k * f + g
        self.observation_space = spaces.Box(0.0, 1.0, (self._obs_dim,), np.float32)
        self._steps: Generator[DecisionContext, int | None, EpisodeResult] | None = None
        self._ctx: DecisionContext | None = None
        self._order: list[int] = []
        self._mask = np.zeros(k, bool)
        self._observer = Observer(self.config)
        self._area = 0.0
        self._t = 0.0
        self.result: EpisodeResult | None = None
        """the finished episode's result (metrics, map, decisions), once an episode has ended"""
        self.episode_config: EpisodeConfig | None = None

    # -- gymnasium API --------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - RESET_OPTIONS)
        if unknown:
            raise ConfigError(
                f"reset options: unknown {unknown[0]!r}; known: {', '.join(sorted(RESET_OPTIONS))}"
            )
        for _ in range(20):  # a world whose first map has no frontier at all is skipped
            spec = options.get("world") or self._draw_world()
            ep_seed = int(options.get("episode_seed", self.np_random.integers(2**31 - 1)))
            start = options.get("start", self.episode.start)
            if start is not None:  # (x, y) or (x, y, yaw) in the world's frame
                xs = [float(v) for v in start]
                if len(xs) not in (2, 3):
                    raise ConfigError(f"options['start']: (x, y) or (x, y, yaw), got {start!r}")
                start = (xs[0], xs[1], xs[2] if len(xs) == 3 else 0.0)
            cfg = replace(self.episode, world=spec, seed=ep_seed, start=start)
            self.episode_config = cfg
            self._observer = Observer(self.config)
            self._area, self._t = 0.0, 0.0
            self.result = None
            self._steps = episode_steps(
                cfg, selector=_AgentSelector(self.config.dopt, self.config.candidates), external=True
            )
            try:
                ctx = next(self._steps)
            except StopIteration as stop:
                self.result = stop.value
                if "world" in options:
                    raise RuntimeError(f"world {spec!r}: the episode ended before any decision") from None
                continue
            self._area = ctx.grid.known_area_m2()
            self._t = ctx.t
            return self._observe(ctx), self._info()
        raise RuntimeError("20 worlds in a row ended before their first decision")

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._steps is None or self._ctx is None:
            raise RuntimeError("call reset() before step() (or after the episode ended)")
        a = int(action)
        n_valid = int(self._mask.sum())
        invalid = not (0 <= a < len(self._mask) and self._mask[a])
        slot = a % n_valid if invalid else a
        idx = self._order[slot]
        self._observer.note_choice(self._ctx.candidates[idx])
        try:
            ctx = self._steps.send(idx)
        except StopIteration as stop:
            res: EpisodeResult = stop.value
            self.result = res
            area = res.grid.known_area_m2()
            t_end = float(res.coverage_t[-1])
            reward = self._reward(area, t_end, final=True)
            terminated = res.metrics.stop_reason in STOPPED_BY_ITSELF
            self._steps, self._ctx = None, None
            self._mask = np.zeros_like(self._mask)
            obs = np.zeros(self._obs_dim, np.float32)
            info = self._info() | {"invalid_action": invalid, "metrics": _short_metrics(res)}
            return obs, reward, bool(terminated), not terminated, info
        reward = self._reward(ctx.grid.known_area_m2(), ctx.t)
        obs = self._observe(ctx)
        return obs, reward, False, False, self._info() | {"invalid_action": invalid}

    def action_masks(self) -> np.ndarray:
        """Valid action slots (sb3-contrib's MaskablePPO calls this)."""
        return self._mask.copy()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self._ctx is None:
            return None
        ctx = self._ctx
        data = ctx.grid.data
        img = np.full((*data.shape, 3), 128, np.uint8)
        img[data == CellState.FREE] = 255
        img[data == CellState.OCCUPIED] = 0
        for slot, idx in enumerate(self._order):
            cx, cy = ctx.grid.world_to_cell(*ctx.candidates[idx].centroid)
            if ctx.grid.in_bounds(cx, cy):
                img[int(cy), int(cx)] = (230, 120, 0) if slot else (200, 0, 0)
        rx, ry = ctx.grid.world_to_cell(ctx.pose.x, ctx.pose.y)
        if ctx.grid.in_bounds(rx, ry):
            img[int(ry), int(rx)] = (0, 0, 220)
        return np.ascontiguousarray(img[::-1])

    # -- internals ------------------------------------------------------------------------------------
    def _draw_world(self) -> str:
        from explorl.world.generators import GENERATORS

        spec = self.worlds[int(self.np_random.integers(len(self.worlds)))]
        if spec in GENERATORS:
            lo, hi = self.world_seeds
            return f"{spec}:{int(self.np_random.integers(lo, hi + 1))}"
        return spec

    def _reward(self, area: float, t: float, final: bool = False) -> float:
        cfg = self.config
        potential = 0.0 if final else cfg.shaping_per_m2 * area
        r = potential - cfg.shaping_per_m2 * self._area - (t - self._t) / cfg.reward_unit_s
        self._area, self._t = area, t
        return float(r)

    def _info(self) -> dict[str, Any]:
        return {"action_mask": self._mask.copy(), "t": self._t, "known_area": self._area}

    def _observe(self, ctx: DecisionContext) -> np.ndarray:
        self._ctx = ctx
        obs, self._mask, self._order = self._observer.observe(ctx)
        return obs


class Observer:
    """The env's observation of a decision, shared with the learned selector in the exploration loop.

    Keeps what an observation needs beyond the decision itself: the goals chosen so far (``visits``)
    and the number of decisions.
    """

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.goals: list[np.ndarray] = []
        self.decisions = 0
        self._scales = config.feature_scales()
        if config.dopt:
            from explorl.decision.dopt import ExplorbSelector

            self._scorer: ExplorbSelector | None = ExplorbSelector()
        else:
            self._scorer = None

    @property
    def needs_graph(self) -> bool:
        return self.config.dopt

    def note_choice(self, cand: Candidate) -> None:
        self.goals.append(np.asarray(cand.centroid, float).copy())
        self.decisions += 1

    def observe(self, ctx: DecisionContext) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """(observation, valid-slot mask, candidate index of every valid slot)."""
        cfg = self.config
        cands = ctx.candidates
        order = sorted(range(len(cands)), key=lambda i: (cands[i].path_length, i))[: cfg.k_max]
        mask = np.zeros(cfg.k_max, bool)
        mask[: len(order)] = True
        dopt = np.zeros(len(cands))
        if self._scorer is not None and len(cands) > 1 and ctx.graph is not None:
            scores = self._scorer.select(ctx).scores
            u = np.asarray(scores if scores is not None else np.zeros(len(cands)), float)
            u = np.where(np.isfinite(u), u, 0.0)
            top = float(np.max(np.abs(u))) if len(u) else 0.0
            dopt = np.clip(u / top, 0.0, 1.0) if top > 0 else dopt
        elif self._scorer is not None and len(cands) == 1:
            dopt[:] = 1.0
        raw = candidate_features(ctx, self.goals, dopt, cfg.visit_radius_m)
        off, scale = self._scales
        feats = np.zeros((cfg.k_max, len(CANDIDATE_FEATURES)), np.float32)
        if order:
            feats[: len(order), 0] = 1.0
            feats[: len(order), 1:] = (raw[order] + off) / scale
        glob = np.array(
            [
                ctx.t / cfg.time_scale_s,
                ctx.grid.known_area_m2() / cfg.area_scale_m2,
                len(cands) / cfg.k_max,
                self.decisions / 100.0,
            ],
            np.float32,
        )
        obs = np.clip(np.concatenate([feats.ravel(), glob]), 0.0, 1.0).astype(np.float32)
        return obs, mask, order


def _short_metrics(res: EpisodeResult) -> dict[str, Any]:
    m = res.metrics
    return {
        "world": m.world,
        "seed": m.seed,
        "completed": m.completed,
        "exploration_time": m.exploration_time,
        "coverage_free": m.coverage_free,
        "path_length": m.path_length,
        "decisions": m.decisions,
    }


def register() -> None:
    if ENV_ID not in gym.registry:  # as explorl.register_envs (the package root may not be imported here)
        gym.register(id=ENV_ID, entry_point="explorl.rl.env:FrontierExplorationEnv")


register()
