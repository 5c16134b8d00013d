"""Policy search for the ``learned`` selector: CMA-ES (pycma) on the weights of :mod:`explorl.rl.learned`.

The objective is the metric: the exploration time of whole episodes (an unfinished one counts to its
budget), i.e. minus the undiscounted return of ``explorl/FrontierExploration-v2`` without shaping, a
Monte-Carlo estimate from complete episodes; members are ranked on their mean time relative to the
starting rule's on the same worlds. Every generation draws fresh training
worlds (every generator, seeds in ``world_seeds``) and episode seeds; every member of the population
and the starting rule run on the same ones (common random numbers), so the ranking compares rules,
not worlds. The search starts from the better of ``nearest`` and explore_lite's cost on the first
generation's worlds (``start='auto'``), so it begins at the best heuristic and moves only when the
episodes say so.

Why CMA-ES and not the DQN trainer or MaskablePPO: twelve weights (with ``hidden``, a small residual
network's parameters too) and an episode-level objective; the per-decision value methods spent
30,000 decisions (75 minutes) to end 20-50 % slower than explore_lite (docs/rl.md), while a
generation here is ~100 episodes in ~1 minute on 2 cores and its ranking is the benchmark's own
figure.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from explorl.core.config import OdometryNoiseConfig
from explorl.core.errors import ConfigError
from explorl.core.fileio import atomic_write_text
from explorl.rl.features import UNKNOWN_COUNTS
from explorl.rl.learned import (
    RESIDUAL_INPUTS,
    START_WEIGHTS,
    WEIGHT_STEPS,
    WEIGHTS,
    LinearModel,
    Residual,
    load_model,
    packaged_model_path,
)
from explorl.sim.episode import EpisodeConfig

TRAIN_WORLDS = ("bookstore", "house", "maze", "office")
RESIDUAL_STEPS = {"u": 1.0, "b": 1.0, "a": 3.0}
"""a step of one standard deviation for the residual's parameters: ``u`` and ``b`` act on
standardised inputs, ``a`` is metres of path"""
MAX_HIDDEN = 8

Rule = tuple[dict[str, float], Residual | None]
"""a rule the search runs: the linear weights and the residual (``None``: none)"""


@dataclass(frozen=True)
class SearchConfig:
    generations: int = 14
    popsize: int = 10
    worlds_per_generation: int = 20
    """every member runs all of them; on 40 worlds two rules' paired difference still has a 95 %
    interval of +-4 % (one episode's time swings by ~12 % with a small change of rule), so a
    generation needs tens of worlds to rank anything"""
    worlds: tuple[str, ...] = TRAIN_WORLDS
    """generator names (cycled through in every generation) or fixed world specs"""
    world_seeds: tuple[int, int] = (0, 999)
    """generated worlds are drawn with seeds in this inclusive range; evaluate outside it"""
    size_range: tuple[float, float] = (0.8, 1.3)
    """a generated world's width and height are its generator's default times a factor drawn
    uniformly in this range, each on its own (``GEN:SEED@WxH``); (1, 1): the default sizes"""
    candidates: str = "components"
    unknown_counts: str = "disc"
    """how the model counts gain and novelty (:data:`explorl.rl.features.UNKNOWN_COUNTS`)"""
    start: str = "auto"
    """'nearest', 'explore_lite', 'auto' (the better of the two on the first generation's worlds),
    'learned' (the packaged model's weights: a search that goes on from it, e.g. with a new feature) or
    'learned:MODEL.json' (another model's weights; its own ``unknown_counts`` is not carried over)"""
    sigma0: float = 0.25
    """initial step size, in units of :data:`explorl.rl.learned.WEIGHT_STEPS`"""
    decide_every_s: float | None = 3.0
    """the decision cycle trained in (and stored in the model): re-decide every 3 s while driving
    (explore_lite's planner rate) when the map grew; None: blocking goals"""
    run_every_s: float | None = None
    """the cycle stored in the written model instead of ``decide_every_s`` (a rule trained in one
    cycle may run faster in another: the packaged model is trained every 3 s and runs every 1.5 s);
    None: the training cycle"""
    perfect_slam: bool = True
    """train with perfect localisation (~1.8x faster episodes; the evaluation runs SLAM on)"""
    clean_slam: bool = False
    """train with SLAM on, but noise-free odometry and no tracking loss: the SLAM map's shape (its
    walls and frontiers) without its noise; needs ``perfect_slam=False``"""
    hidden: int = 0
    """hidden units of a :class:`~explorl.rl.learned.Residual` searched with the weights (0: the
    linear rule alone); it starts at 0 (the starting rule exactly)"""
    budget_s: float | None = None
    seed: int = 0
    jobs: int = 2

    def __post_init__(self) -> None:
        from explorl.decision.candidates import CANDIDATE_SETS

        if self.generations < 1 or self.popsize < 2 or self.worlds_per_generation < 1:
            raise ConfigError("SearchConfig: generations and worlds_per_generation >= 1, popsize >= 2")
        if not 0 <= self.hidden <= MAX_HIDDEN:
            raise ConfigError(f"SearchConfig.hidden: 0 to {MAX_HIDDEN} hidden units, got {self.hidden}")
        if self.start.startswith("learned:"):
            m = load_model(self.start.removeprefix("learned:"))  # a one-line error naming the file
            if m.residual is not None and m.residual.hidden != self.hidden:
                raise ConfigError(
                    f"SearchConfig.start: {self.start!r} has a residual of {m.residual.hidden} hidden "
                    f"units; give hidden={m.residual.hidden} to go on from it"
                )
        elif self.start not in ("auto", "learned", *START_WEIGHTS):
            known = ", ".join(START_WEIGHTS)
            raise ConfigError(
                f"SearchConfig.start: {self.start!r}; choose from auto, learned, learned:MODEL.json, {known}"
            )
        if self.candidates not in CANDIDATE_SETS:
            known = ", ".join(CANDIDATE_SETS)
            raise ConfigError(f"SearchConfig.candidates: {self.candidates!r} is not one of {known}")
        if self.unknown_counts not in UNKNOWN_COUNTS:
            known = ", ".join(UNKNOWN_COUNTS)
            raise ConfigError(f"SearchConfig.unknown_counts: {self.unknown_counts!r} is not one of {known}")
        for name in ("decide_every_s", "run_every_s"):
            d = getattr(self, name)
            if d is not None and not (np.isfinite(d) and d > 0):
                raise ConfigError(f"SearchConfig.{name}: a positive period [s] or None, got {d!r}")
        if self.clean_slam and self.perfect_slam:
            raise ConfigError("SearchConfig.clean_slam: needs perfect_slam=False (SLAM on, without noise)")
        if not self.worlds:
            raise ConfigError("SearchConfig.worlds: give at least one world")
        if self.world_seeds[0] > self.world_seeds[1]:
            raise ConfigError(f"SearchConfig.world_seeds: empty range {self.world_seeds}")
        if not 0.4 <= self.size_range[0] <= self.size_range[1] <= 4.0:
            raise ConfigError(f"SearchConfig.size_range: need 0.4 <= LO <= HI <= 4, got {self.size_range}")


@dataclass
class Generation:
    index: int
    worlds: list[str]
    population_mean_s: float
    best_s: float
    mean_model_s: float
    """the distribution's mean at this generation's start (the model so far) on its worlds"""
    start_s: float
    """the starting rule on the same worlds (paired reference)"""
    weights: dict[str, float]
    """the distribution's mean after this generation"""
    seconds: float
    episodes: int
    residual: dict[str, Any] | None = None
    """the distribution's mean residual after this generation (``Residual.to_dict``), if searched"""


@dataclass
class SearchResult:
    config: SearchConfig
    model: LinearModel
    start: str
    start_times: dict[str, float] = field(default_factory=dict)
    start_weights: dict[str, float] = field(default_factory=dict)
    """the weights of the rule it started from"""
    start_residual: Residual | None = None
    generations: list[Generation] = field(default_factory=list)
    seconds: float = 0.0
    episodes: int = 0
    decisions: int = 0

    @property
    def decisions_per_second(self) -> float:
        return self.decisions / self.seconds if self.seconds > 0 else 0.0


def episode_job(
    job: tuple[EpisodeConfig, dict[str, float], str, str, Residual | None],
) -> tuple[float, bool, float, int]:
    """One episode of a rule (top-level, for the process pool): exploration time, completed,
    coverage_free, decisions."""
    from explorl.rl.learned import LearnedSelector
    from explorl.sim.episode import run_episode

    cfg, weights, candidates, counts, residual = job
    sel = LearnedSelector(LinearModel(weights, candidates, unknown_counts=counts, residual=residual))
    m = run_episode(cfg, selector=sel).metrics
    return m.exploration_time, m.completed, m.coverage_free, m.decisions


def _steps(hidden: int) -> np.ndarray:
    """The search's unit of every entry of its vector: the weights, then ``u`` (row by row), ``b``, ``a``."""
    n_in = len(RESIDUAL_INPUTS)
    return np.concatenate(
        [
            [WEIGHT_STEPS[w] for w in WEIGHTS],
            np.full(hidden * n_in, RESIDUAL_STEPS["u"]),
            np.full(hidden, RESIDUAL_STEPS["b"]),
            np.full(hidden, RESIDUAL_STEPS["a"]),
        ]
    )


def decode(x: np.ndarray, hidden: int) -> Rule:
    """The rule of a search vector (in units of :func:`_steps`)."""
    v = np.asarray(x, float) * _steps(hidden)
    k = len(WEIGHTS)
    weights = {w: float(val) for w, val in zip(WEIGHTS, v[:k], strict=True)}
    if hidden == 0:
        return weights, None
    n_in = len(RESIDUAL_INPUTS)
    u = v[k : k + hidden * n_in].reshape(hidden, n_in)
    b = v[k + hidden * n_in : k + hidden * (n_in + 1)]
    a = v[k + hidden * (n_in + 1) :]
    return weights, Residual(u.copy(), b.copy(), a.copy())


def encode(rule: Rule, hidden: int) -> np.ndarray:
    """The search vector of a rule (its residual at 0 when it has none)."""
    weights, residual = rule
    v = np.array([weights.get(w, 0.0) for w in WEIGHTS])
    if hidden:
        r = residual if residual is not None else Residual.zeros(hidden)
        v = np.concatenate([v, r.u.ravel(), r.b, r.a])
    out: np.ndarray = v / _steps(hidden)
    return out


def draw_worlds(cfg: SearchConfig, rng: np.random.Generator) -> list[tuple[str, int]]:
    """(world spec, episode seed) for one generation: generators cycled, seeds (and sizes) drawn in
    range."""
    from explorl.world.generators import DEFAULT_SIZES, GENERATORS

    out = []
    lo, hi = cfg.world_seeds
    for k in range(cfg.worlds_per_generation):
        spec = cfg.worlds[k % len(cfg.worlds)]
        if spec in GENERATORS:
            kind = spec
            spec = f"{kind}:{int(rng.integers(lo, hi + 1))}"
            if cfg.size_range != (1.0, 1.0):
                fx, fy = rng.uniform(*cfg.size_range, size=2)
                w, h = DEFAULT_SIZES[kind]
                spec += f"@{w * fx:.1f}x{h * fy:.1f}"
        out.append((spec, int(rng.integers(2**31 - 1))))
    return out


def start_rules(start: str) -> dict[str, Rule]:
    """The rules a search may start from, by name: both hand-written rules for ``auto``, the
    packaged model for ``learned``, else the one named (a model's residual with it)."""
    if start == "auto":
        return {k: (dict(w), None) for k, w in START_WEIGHTS.items()}
    if start == "learned" or start.startswith("learned:"):
        m = load_model(packaged_model_path() if start == "learned" else start.removeprefix("learned:"))
        return {start: (dict(m.weights), m.residual)}
    return {start: (dict(START_WEIGHTS[start]), None)}


def episodes_total(cfg: SearchConfig) -> int:
    """Episodes a whole search runs (for a progress bar)."""
    starts = len(START_WEIGHTS) if cfg.start == "auto" else 1
    return cfg.worlds_per_generation * (starts + cfg.generations * (cfg.popsize + 2))


def episode_base(cfg: SearchConfig) -> EpisodeConfig:
    """The episode every rule of the search runs (its world and seed set per episode): the search's
    localisation (perfect, SLAM on, or SLAM without its noise), budget, candidates and cycle."""
    base = EpisodeConfig(
        perfect_slam=cfg.perfect_slam,
        budget_s=cfg.budget_s,
        candidates=cfg.candidates,
        decide_every_s=cfg.decide_every_s,
    )
    if cfg.clean_slam:
        never_lost = replace(base.slam, lost_below=0)
        base = replace(base, slam=never_lost, odometry=OdometryNoiseConfig(perfect=True))
    return base


def search(
    cfg: SearchConfig,
    out: str | Path,
    on_generation: Callable[[Generation], None] | None = None,
    on_episode: Callable[[Any], None] | None = None,
) -> SearchResult:
    """Run the search; ``out/search.json`` (config, every generation, the current model) is rewritten
    after each generation; ``on_episode`` is called as each episode finishes (progress bars)."""
    import cma

    from explorl.core.threads import map_pinned

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(cfg.seed)
    base = episode_base(cfg)
    t0 = time.perf_counter()
    result = SearchResult(cfg, LinearModel({}, cfg.candidates, unknown_counts=cfg.unknown_counts), cfg.start)

    def episodes(rules: list[Rule], worlds: list[tuple[str, int]]) -> np.ndarray:
        jobs = [
            (replace(base, world=w, seed=s), ws, cfg.candidates, cfg.unknown_counts, res)
            for ws, res in rules
            for w, s in worlds
        ]
        res = map_pinned(episode_job, jobs, cfg.jobs, on_episode)
        result.episodes += len(res)
        result.decisions += sum(int(r[3]) for r in res)
        return np.array([r[0] for r in res], float).reshape(len(rules), len(worlds))

    worlds = draw_worlds(cfg, rng)
    starts = start_rules(cfg.start)
    first = episodes(list(starts.values()), worlds)
    result.start_times = {n: float(t) for n, t in zip(starts, first.mean(axis=1), strict=True)}
    start = min(result.start_times, key=result.start_times.__getitem__)
    result.start = start
    result.start_weights = dict(starts[start][0])
    result.start_residual = starts[start][1]
    es = cma.CMAEvolutionStrategy(
        encode(starts[start], cfg.hidden),
        cfg.sigma0,
        {"popsize": cfg.popsize, "seed": cfg.seed + 1, "verbose": -9, "CMA_diagonal": False},
    )
    for g in range(cfg.generations):
        tg = time.perf_counter()
        n0 = result.episodes
        if g > 0:
            worlds = draw_worlds(cfg, rng)
        xs = es.ask()
        mean = decode(es.mean, cfg.hidden)
        t = episodes([decode(np.asarray(x), cfg.hidden) for x in xs] + [mean, starts[start]], worlds)
        times = t.mean(axis=1)
        pop = times[: len(xs)]
        # rank on the time relative to the starting rule on each world, so a big world's swings do
        # not outweigh the rest (the same ranking as the mean time when every world weighs alike)
        es.tell(xs, (t[: len(xs)] / t[-1]).mean(axis=1).tolist())
        after = decode(es.mean, cfg.hidden)
        gen = Generation(
            g,
            [w for w, _ in worlds],
            float(pop.mean()),
            float(pop.min()),
            float(times[-2]),
            float(times[-1]),
            after[0],
            time.perf_counter() - tg,
            result.episodes - n0,
            after[1].to_dict() if after[1] is not None else None,
        )
        result.generations.append(gen)
        result.model = _model(cfg, result, after)
        result.seconds = time.perf_counter() - t0
        atomic_write_text(out / "search.json", json.dumps(_log(result), indent=1) + "\n")
        if on_generation is not None:
            on_generation(gen)
    result.seconds = time.perf_counter() - t0
    result.model = _model(cfg, result, decode(es.mean, cfg.hidden))
    return result


def _model(cfg: SearchConfig, result: SearchResult, rule: Rule) -> LinearModel:
    meta = {
        "trained_by": "explorl train-online --method search",
        "config": _plain(asdict(cfg)),
        "start": result.start,
        "start_weights": result.start_weights,
        **({"start_residual": result.start_residual.to_dict()} if result.start_residual is not None else {}),
        "start_times_s": result.start_times,
        "generations": len(result.generations),
        "episodes": result.episodes,
        "decisions": result.decisions,
        "seconds": round(result.seconds, 1),
    }
    return LinearModel(
        rule[0],
        cfg.candidates,
        decide_every_s=cfg.decide_every_s if cfg.run_every_s is None else cfg.run_every_s,
        meta=meta,
        unknown_counts=cfg.unknown_counts,
        residual=rule[1],
    )


def _log(result: SearchResult) -> dict[str, Any]:
    return {
        "config": _plain(asdict(result.config)),
        "start": result.start,
        "start_weights": result.start_weights,
        "start_times_s": result.start_times,
        "episodes": result.episodes,
        "decisions": result.decisions,
        "seconds": round(result.seconds, 1),
        "generations": [asdict(g) for g in result.generations],
        "weights": result.model.weights,
        "residual": result.model.residual.to_dict() if result.model.residual is not None else None,
    }


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
