"""Heuristic frontier selectors: the baselines of the study and of explore_lite / rrt_exploration."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from explorl.decision.base import Choice, DecisionContext, FrontierSelector


class Nearest:
    """The candidate with the shortest planned path."""

    name = "nearest"
    clustering = "mean_shift"
    needs_graph = False

    def select(self, ctx: DecisionContext) -> Choice:
        if not ctx.candidates:
            return Choice(None)
        return Choice(int(np.argmin([c.path_length for c in ctx.candidates])))


class GreedyGain:
    """The candidate with the largest information gain (ties: the nearer one)."""

    name = "greedy_gain"
    clustering = "mean_shift"
    needs_graph = False

    def select(self, ctx: DecisionContext) -> Choice:
        if not ctx.candidates:
            return Choice(None)
        keys = [(-c.gain, c.path_length) for c in ctx.candidates]
        return Choice(min(range(len(keys)), key=keys.__getitem__))


@dataclass
class ExploreLite:
    """explore_lite: cost = potential_scale * distance - gain_scale * frontier size (both in metres).

    Launch defaults: potential_scale 3.0, gain_scale 1.0, min_frontier_size 0.75 m; frontiers are
    8-connected components of frontier cells; the lowest cost wins. (explore_lite's 30 s progress
    timeout and goal blacklist are the navigation layer's, shared by every selector.)
    """

    potential_scale: float = 3.0
    gain_scale: float = 1.0
    min_frontier_size_m: float = 0.75
    name: str = "explore_lite"
    clustering: str = "components"
    needs_graph: bool = False

    def select(self, ctx: DecisionContext) -> Choice:
        res = ctx.grid.resolution
        best, best_cost = None, np.inf
        for i, c in enumerate(ctx.candidates):
            if c.size * res < self.min_frontier_size_m:
                continue
            cost = self.potential_scale * c.path_length - self.gain_scale * c.size * res
            if cost < best_cost:
                best, best_cost = i, cost
        return Choice(best)


@dataclass
class RrtRevenue:
    """rrt_exploration's assigner: revenue = info_gain * 3.0 - Euclidean distance; candidates within the
    3.0 m hysteresis radius of the robot get their gain doubled; the highest revenue wins."""

    info_multiplier: float = 3.0
    hysteresis_radius_m: float = 3.0
    hysteresis_gain: float = 2.0
    name: str = "rrt_revenue"
    clustering: str = "mean_shift"
    needs_graph: bool = False

    def select(self, ctx: DecisionContext) -> Choice:
        if not ctx.candidates:
            return Choice(None)
        rev = []
        for c in ctx.candidates:
            d = float(np.hypot(c.centroid[0] - ctx.pose.x, c.centroid[1] - ctx.pose.y))
            gain = c.gain * (self.hysteresis_gain if d <= self.hysteresis_radius_m else 1.0)
            rev.append(gain * self.info_multiplier - d)
        return Choice(int(np.argmax(rev)))


class RandomFrontier:
    """A uniformly random candidate (seeded by the episode)."""

    name = "random"
    clustering = "mean_shift"
    needs_graph = False

    def select(self, ctx: DecisionContext) -> Choice:
        if not ctx.candidates:
            return Choice(None)
        return Choice(int(ctx.rng.integers(len(ctx.candidates))))


HEURISTICS: dict[str, Callable[[], FrontierSelector]] = {
    "nearest": Nearest,
    "greedy_gain": GreedyGain,
    "explore_lite": ExploreLite,
    "rrt_revenue": RrtRevenue,
    "random": RandomFrontier,
}
"""the hand-written selectors by name (the registry, :mod:`explorl.cycle.registry`, adds ExplORB's and
the learned ones)"""
