"""Rollout improvement of nearest (the probe behind `explorl bench rollout`)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from explorl.rl.rollout import noise_spread, play, rollout_improvement
from explorl.sim.episode import EpisodeConfig, run_episode

CFG = EpisodeConfig(
    world="maze:1@6x6", selector="nearest", seed=1, perfect_slam=True, candidates="components", budget_s=300.0
)


def test_playing_nearests_ranking_is_the_nearest_episode() -> None:
    p = play(CFG, [], 2)
    m = run_episode(CFG).metrics
    assert p.completed and (p.time_s, p.completed) == (m.exploration_time, m.completed)
    assert p.decisions == len(p.ranked) > 5 and all(1 <= len(r) <= 2 for r in p.ranked)


def test_a_rollouts_noise_is_its_own_only_after_the_prefix() -> None:
    """The state at the prefix's last decision is the episode's own (the same candidates, ranked the
    same); from there the noise comes from the rollout's seed: another future, the same one for the
    same seed."""
    cfg = replace(CFG, perfect_slam=False)  # SLAM on: the odometry and landmark noise matter
    base = play(cfg, [], 2)
    d = 4
    prefix = [r[0] for r in base.ranked[: d + 1]]
    a, b, c = play(cfg, prefix, 2, 11), play(cfg, prefix, 2, 11), play(cfg, prefix, 2, 12)
    assert a == b
    for p in (a, c):
        assert p.ranked[: d + 1] == base.ranked[: d + 1]
        assert (p.time_s, p.ranked) != (base.time_s, base.ranked)
    assert a.time_s != c.time_s


@pytest.mark.slow
def test_the_rollout_figure_is_the_episode_of_its_choices_on_its_own_noise() -> None:
    res = rollout_improvement(CFG, k=2, m=1)
    assert res.nearest_s == play(CFG, [], 2).time_s
    assert len(res.choices) == res.decisions and res.episodes > res.decisions
    again = play(CFG, res.choices, 2)
    assert (again.time_s, again.completed, again.decisions) == (
        res.rollout_s,
        res.rollout_completed,
        res.decisions,
    )
    with pytest.raises(ValueError, match="k and m"):
        rollout_improvement(CFG, k=0)


@pytest.mark.slow
def test_the_noise_spread_follows_each_candidate_from_the_same_state() -> None:
    cfg = replace(CFG, perfect_slam=False)
    base, rows = noise_spread(cfg, fractions=(0.5,), k=2, n=3)
    d = base.decisions // 2
    assert [r.candidate for r in rows] == base.ranked[d] and [r.rank for r in rows] == list(range(len(rows)))
    assert all(r.decision == d and r.n == 3 and r.std_s >= 0.0 and r.mean_s > 0.0 for r in rows)
    assert any(r.std_s > 0.0 for r in rows)  # with SLAM on, fresh noise gives other episodes
    assert noise_spread(cfg, fractions=(0.5,), k=2, n=3)[1] == rows  # the same seed, the same figures
    with pytest.raises(ValueError, match="n >= 2"):
        noise_spread(cfg, n=1)
