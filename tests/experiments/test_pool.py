"""The episode pool's warm-up: one-off costs stay out of the episodes' wall times, results unchanged."""

from __future__ import annotations

import os

import pytest

from explorl.core.errors import ExplorlError
from explorl.core.threads import map_pinned
from explorl.experiments.pool import WARMUP_BUDGET_S, run_many, warmup_configs
from explorl.sim.episode import EpisodeConfig

_WARMED: list[int] = []


def _warm(tag: str) -> None:
    _WARMED.append(os.getpid())
    assert tag == "tag"


def _who(item: int) -> tuple[int, int, list[int]]:
    return item, os.getpid(), list(_WARMED)


def test_warmup_runs_once_in_every_worker_before_its_first_item() -> None:
    out = map_pinned(_who, list(range(6)), jobs=2, warmup=(_warm, ("tag",)))
    assert [o[0] for o in out] == list(range(6))
    for _, pid, warmed in out:
        assert warmed == [pid]  # this worker warmed up, once, before the item ran


def test_warmup_in_process_when_one_job_and_not_for_no_items() -> None:
    _WARMED.clear()
    out = map_pinned(_who, [0, 1], jobs=1, warmup=(_warm, ("tag",)))
    assert [o[2] for o in out] == [[os.getpid()], [os.getpid()]]
    _WARMED.clear()
    assert map_pinned(_who, [], jobs=1, warmup=(_warm, ("tag",))) == []
    assert _WARMED == []


def test_warmup_configs_one_short_episode_per_selector_cycle_and_mode() -> None:
    configs = [
        EpisodeConfig(world=w, selector=s, seed=k, budget_s=900.0, decide_every_s=cy)
        for w in ("aws_house", "aws_bookstore")
        for s in ("nearest", "explorb")
        for cy in (None, 3.0)
        for k in range(3)
    ]
    warm = warmup_configs(configs)
    assert [(c.selector, c.decide_every_s) for c in warm] == [
        ("nearest", None),
        ("nearest", 3.0),
        ("explorb", None),
        ("explorb", 3.0),
    ]
    assert {c.world for c in warm} == {"aws_house"}
    assert {c.budget_s for c in warm} == {WARMUP_BUDGET_S}
    assert {c.seed for c in warm} == {0}


def test_warmed_up_episodes_give_the_same_results() -> None:
    configs = [EpisodeConfig(world="aws_house", selector="nearest", seed=k, budget_s=40.0) for k in (1, 2)]
    cold = run_many(configs, jobs=1)
    warm = run_many(configs, jobs=1, warmup=True)
    timing = ("wall_time", "real_time_factor", "wall_breakdown", "decision_ms_median", "decision_ms_p95")
    for a, b in zip(cold, warm, strict=True):
        for m in (a, b):
            for key in timing:
                m.pop(key, None)
        assert a == b


def test_a_failing_warm_up_episode_leaves_the_error_to_the_episode_itself() -> None:
    from explorl.experiments.pool import warm_up

    bad = EpisodeConfig(world="aws_house", selector="learned:/nonexistent/model.json", budget_s=40.0)
    warm_up([bad])  # no error here: the pool would break, and the message with it
    with pytest.raises(ExplorlError, match=r"nonexistent/model\.json"):
        run_many([bad], jobs=1, warmup=True)
