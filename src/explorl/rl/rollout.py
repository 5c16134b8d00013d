"""Rollout improvement of ``nearest``: how much faster frontier choice alone can make an episode.

One step of policy iteration over the best heuristic: at every decision, each of the ``k`` candidates
nearest by path is tried by ``m`` rollouts. A rollout replays the episode up to that decision with the
choices kept so far, sends the candidate, and lets ``nearest`` decide the rest. Each rollout draws its
sensor and odometry noise from that decision on from a seed of its own. The candidate with the
shortest mean time (an unfinished rollout counts at its budget plus a penalty) is kept, and the episode
goes on with its own noise.

Re-drawing the noise matters: with the episode's own noise a rollout knows the future. It can then pick
whichever branch happens to be lucky: from one state with the same choices, the noise alone moves the
house's exploration time by a standard deviation of 3-17 % (docs/learned.md). That branch's time says
nothing about a rule a robot could follow.

The rollouts drive in the true world, unknown parts included. That is knowledge a selector reading
only the map does not have, so the result bounds what frontier choice could save; it does not show
what a learner could save. This is a probe and a teacher, not a selector. An episode costs ``k * m``
episodes per decision, and every rollout replays the episode from its start (the SLAM's iSAM2 state
cannot be copied). The same seed gives the same result.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from explorl.core.rng import make_rng
from explorl.decision.base import DecisionContext
from explorl.sim.episode import EpisodeConfig, episode_steps
from explorl.sim.plant import Plant

UNFINISHED_PENALTY_S = 1e4
"""added to an unfinished rollout's time, so any finished one is preferred"""


@dataclass(frozen=True)
class Play:
    """One episode driven by a prefix of choices, then by ``nearest``."""

    time_s: float
    """exploration time; an unfinished run counts at its budget"""
    completed: bool
    decisions: int
    """decisions with candidates"""
    ranked: list[list[int]]
    """per decision, the indices of the ``k`` candidates nearest by path, nearest first"""

    @property
    def score(self) -> float:
        return self.time_s + (0.0 if self.completed else UNFINISHED_PENALTY_S)


def nearest_ranking(ctx: DecisionContext, k: int) -> list[int]:
    """The ``k`` candidates nearest by path, nearest first (``nearest``'s choice is the first)."""
    order = np.argsort([c.path_length for c in ctx.candidates], kind="stable")
    return [int(i) for i in order[:k]]


def play(cfg: EpisodeConfig, prefix: list[int], k: int, noise_seed: int | None = None) -> Play:
    """The episode of ``cfg``: the choices of ``prefix`` (candidate indices, one per decision with
    candidates), then ``nearest``'s. With ``noise_seed``, the noise is drawn from that seed once the
    prefix's last decision is taken, so the episode's state there is its own and its future is not."""
    plants: list[Plant] = []
    gen = episode_steps(cfg, external=True, on_plant=plants.append)
    ranked: list[list[int]] = []
    try:
        ctx = next(gen)
        while True:
            d = len(ranked)
            ranked.append(nearest_ranking(ctx, k))
            choice = prefix[d] if d < len(prefix) else ranked[d][0]
            if noise_seed is not None and d == len(prefix) - 1:
                plants[0].reseed_noise(noise_seed)
            ctx = gen.send(choice)
    except StopIteration as stop:
        m = stop.value.metrics
    t = float(m.exploration_time) if m.completed else float(m.budget)
    return Play(t, bool(m.completed), len(ranked), ranked)


@dataclass(frozen=True)
class RolloutResult:
    world: str
    seed: int
    k: int
    m: int
    perfect_slam: bool
    nearest_s: float
    nearest_completed: bool
    rollout_s: float
    rollout_completed: bool
    decisions: int
    changed: int
    """decisions where the rollouts kept another candidate than ``nearest``'s"""
    episodes: int
    """episodes simulated, the rollouts included"""
    wall_s: float
    choices: list[int]

    @property
    def change(self) -> float:
        """rollout time relative to ``nearest``'s, minus 1"""
        return self.rollout_s / self.nearest_s - 1.0

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "change": self.change}


def rollout_improvement(
    cfg: EpisodeConfig,
    k: int = 3,
    m: int = 2,
    on_decision: Callable[[int, int, float], None] | None = None,
) -> RolloutResult:
    """Rollout improvement of ``nearest`` on the episode of ``cfg`` (its own cycle and candidate set);
    ``on_decision(d, decisions, time_s)`` after each decision with the episode's time so far."""
    if k < 1 or m < 1:
        raise ValueError(f"rollout improvement: k and m must be >= 1, got k={k}, m={m}")
    t0 = time.perf_counter()
    base = cur = play(cfg, [], k)
    noise = make_rng(cfg.seed, "rollout noise")
    prefix: list[int] = []
    episodes, changed = 1, 0
    while len(prefix) < cur.decisions:
        d = len(prefix)
        ranked = cur.ranked[d]
        best = 0
        if len(ranked) > 1:
            scores = []
            for c in ranked:
                trials = [play(cfg, [*prefix, c], k, int(noise.integers(2**31 - 1))) for _ in range(m)]
                scores.append(float(np.mean([p.score for p in trials])))
            episodes += len(ranked) * m
            best = int(np.argmin(scores))
        prefix.append(ranked[best])
        if best != 0:  # the episode with this choice, on its own noise, ranks the later decisions
            changed += 1
            cur = play(cfg, prefix, k)
            episodes += 1
        if on_decision is not None:
            on_decision(len(prefix), cur.decisions, cur.time_s)
    return RolloutResult(
        str(cfg.world), int(cfg.seed), k, m, bool(cfg.perfect_slam), base.time_s, base.completed,
        cur.time_s, cur.completed, cur.decisions, changed, episodes, time.perf_counter() - t0, prefix,
    )  # fmt: skip


def probe_task(args: tuple[EpisodeConfig, int, int]) -> dict[str, Any]:
    """:func:`rollout_improvement` of one episode in a worker (``explorl bench rollout``)."""
    cfg, k, m = args
    return rollout_improvement(cfg, k, m).as_dict()


@dataclass(frozen=True)
class SpreadRow:
    decision: int
    candidate: int
    rank: int
    """0 for nearest's choice"""
    mean_s: float
    std_s: float
    n: int


def noise_spread(
    cfg: EpisodeConfig, fractions: tuple[float, ...] = (0.1, 0.3, 0.5), k: int = 3, n: int = 8
) -> tuple[Play, list[SpreadRow]]:
    """The noise floor under rollout improvement. At the decisions a ``fraction`` of the way through
    ``nearest``'s episode, each of the ``k`` nearest candidates is followed by ``nearest``, ``n`` times,
    each time with the noise from that decision on drawn afresh. It returns each candidate's mean and
    standard deviation of the exploration time: how far apart the choices lie, against how much the
    noise alone moves one episode."""
    if k < 1 or n < 2:
        raise ValueError(f"noise spread: k >= 1 and n >= 2, got k={k}, n={n}")
    base = play(cfg, [], k)
    noise = make_rng(cfg.seed, "noise spread")
    rows = []
    for f in fractions:
        d = min(int(f * base.decisions), base.decisions - 1)
        prefix = [r[0] for r in base.ranked[:d]]
        for rank, c in enumerate(base.ranked[d]):
            t = [play(cfg, [*prefix, c], k, int(noise.integers(2**31 - 1))).time_s for _ in range(n)]
            rows.append(SpreadRow(d, c, rank, float(np.mean(t)), float(np.std(t, ddof=1)), n))
    return base, rows


def spread_task(args: tuple[EpisodeConfig, int, int]) -> list[dict[str, Any]]:
    """:func:`noise_spread` of one episode in a worker, as rows (``explorl bench rollout --spread``)."""
    cfg, k, n = args
    base, rows = noise_spread(cfg, k=k, n=n)
    first = {r.decision: r.mean_s for r in rows if r.rank == 0}
    return [
        {"seed": cfg.seed, "decisions": base.decisions, "nearest_s": base.time_s, **asdict(r),
         "nearest_mean_s": first[r.decision]}
        for r in rows
    ]  # fmt: skip
