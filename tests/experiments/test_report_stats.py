"""The report's statistics a reviewer relies on (issue 15, item 4): Holm-adjusted paired comparisons,
Kaplan-Meier completion with unfinished runs censored, the log-rank test, the small-sample warning."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from explorl.experiments.report import write_report
from explorl.experiments.runner import ExperimentSpec
from explorl.experiments.stats import (
    completion_curve,
    holm,
    logrank_p,
    paired_differences,
    with_holm,
)
from explorl.store.db import EpisodeRow


def test_holm_on_a_textbook_case() -> None:
    # four p-values: sorted 0.01, 0.02, 0.03, 0.04 -> 0.04, 0.06, 0.06, 0.06 (step-down, monotone)
    assert holm([0.03, 0.01, 0.04, 0.02]) == pytest.approx([0.06, 0.04, 0.06, 0.06])
    assert holm([0.5]) == [0.5]
    assert holm([0.9, 0.8]) == pytest.approx([1.0, 1.0])  # 2 x 0.8 capped at 1; never below an earlier one
    out = holm([0.01, math.nan])
    assert out[0] == pytest.approx(0.01) and math.isnan(out[1])


def _runs(sel: str, times: list[float], completed: list[bool]) -> list[dict]:
    return [
        {"world": "w", "selector": sel, "seed": k, "exploration_time": t, "completed": c}
        for k, (t, c) in enumerate(zip(times, completed, strict=True))
    ]


def test_paired_differences_carry_a_t_test_and_holm_changes_the_verdict() -> None:
    rng = np.random.default_rng(0)
    base = rng.uniform(500, 700, 12)
    a = _runs("a", list(base), [True] * 12)
    b = _runs("b", list(base + 30 + rng.normal(0, 20, 12)), [True] * 12)
    c = _runs("c", list(base + 12 + rng.normal(0, 20, 12)), [True] * 12)
    diffs = paired_differences(a + b + c, "a")
    d_b = next(d for d in diffs if d.baseline == "b")
    want = stats.ttest_rel([r["exploration_time"] for r in a], [r["exploration_time"] for r in b]).pvalue
    assert d_b.p_value == pytest.approx(want)
    adjusted = with_holm(diffs)
    assert [d.p_holm for d in adjusted] == pytest.approx(holm([d.p_value for d in diffs]))
    assert all(d.row()[-2].endswith("(Holm)") for d in adjusted)
    assert with_holm(diffs[:1])[0].p_holm is None  # one comparison: nothing to adjust


def test_kaplan_meier_censors_unfinished_runs_instead_of_counting_them_at_the_budget() -> None:
    times = [400.0, 500.0, 600.0, 900.0, 900.0]
    done = [True, True, True, False, False]
    c = completion_curve("s", times, done)
    # no censoring before 900 s: 1/5, 2/5, 3/5 completed, and the censored runs never complete
    np.testing.assert_allclose(c.fraction[:3], [0.2, 0.4, 0.6])
    assert c.fraction.max() == pytest.approx(0.6) and c.median_s == 600.0
    # an early censored run (a failure at 100 s) raises the later steps: the others are 1/4 each
    c2 = completion_curve("s", [100.0, 400.0, 500.0, 600.0, 700.0], [False, True, True, True, True])
    np.testing.assert_allclose(c2.fraction[-1], 1.0)
    assert c2.fraction[np.searchsorted(c2.t, 400.0)] == pytest.approx(0.25)
    assert math.isinf(completion_curve("s", [900.0] * 3, [False] * 3).median_s)


def test_log_rank_separates_fast_from_slow_and_not_equal_sets() -> None:
    fast = [300.0 + 10 * k for k in range(10)]
    slow = [600.0 + 10 * k for k in range(8)] + [900.0, 900.0]
    assert logrank_p(fast, [True] * 10, slow, [True] * 8 + [False] * 2) < 0.001
    assert logrank_p(fast, [True] * 10, fast, [True] * 10) == pytest.approx(1.0)
    assert math.isnan(logrank_p([900.0], [False], [900.0], [False]))


def _episodes(times: dict[str, list[float]], budget: float = 900.0) -> list[EpisodeRow]:
    out = []
    for sel, ts in times.items():
        for k, t in enumerate(ts):
            m = {"selector": sel, "seed": k, "exploration_time": t, "completed": t < budget, "budget": budget}
            out.append(EpisodeRow(len(out) + 1, "d", "w", k, sel, None, t, t < budget, m))
    return out


def test_the_report_warns_on_small_sets_and_shows_censored_completion(tmp_path: Path) -> None:
    small = ExperimentSpec("s", "aws_house", ("a", "b"), (3,))
    eps = _episodes({"a": [500.0, 600.0, 900.0], "b": [550.0, 650.0, 700.0]})
    md, _, _ = write_report(small, eps, tmp_path / "s")
    text = md.read_text()
    assert "Warning: too few runs" in text and "3 runs per selector" in text
    assert "## Time to completion (unfinished runs censored" in text and "log-rank" in text
    assert "completion_km.png" in text and (tmp_path / "s" / "completion_km.png").stat().st_size > 1000
    big = ExperimentSpec("b", "aws_house", ("a", "b"), (12,))
    rng = np.random.default_rng(1)
    eps = _episodes({"a": list(rng.uniform(500, 520, 12)), "b": list(rng.uniform(505, 525, 12))})
    md, _, _ = write_report(big, eps, tmp_path / "b")
    assert "Warning" not in md.read_text()


def _summary_run(sel: str, k: int, extra: dict | None = None, world: str = "w", t: float = 500.0) -> dict:
    m = {
        "world": world, "selector": sel, "seed": k, "exploration_time": t, "completed": True,
        "coverage_free": 0.99, "path_length": 80.0, "t95": 400.0, "wall_time": 2.0,
    }  # fmt: skip
    return m | (extra or {})


@pytest.mark.parametrize(
    ("key", "column", "field"),
    [
        ("turning_in_place_s", "turning [s]", "turning_mean_s"),
        ("artefact_goal_s", "to artefacts [s]", "artefact_mean_s"),
    ],
)
def test_the_summary_shows_a_mean_time_or_a_dash_for_older_runs(key: str, column: str, field: str) -> None:
    """The time turning in place and the time toward artefacts: a mean, or '-' when a run lacks it."""
    from explorl.experiments.stats import HEADER, summarise

    runs = [_summary_run("a", 0, {key: 40.0}), _summary_run("a", 1, {key: 60.0}), _summary_run("b", 0)]
    rows = {s.selector: s for s in summarise(runs)}
    assert getattr(rows["a"], field) == pytest.approx(50.0)
    assert getattr(rows["b"], field) is None
    col = HEADER.index(column)
    assert rows["a"].row()[col] == "50" and rows["b"].row()[col] == "-"
    assert len(rows["a"].row()) == len(HEADER)


def test_bench_explore_draws_the_time_split_per_world_but_not_for_worlds_without_it(tmp_path: Path) -> None:
    from explorl.cli.bench_explore import _plot_time_split
    from explorl.experiments.stats import summarise

    runs = [
        _summary_run("a", 0, {"artefact_goal_s": 100.0}, "w1"),
        _summary_run("b", 0, {"artefact_goal_s": 50.0}, "w1", 400.0),
        _summary_run("a", 0, None, "w2"),
    ]
    _plot_time_split(summarise(runs), tmp_path, "0")
    png = tmp_path / "time_split_w1.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    assert not (tmp_path / "time_split_w2.png").exists()  # older runs without the split


def test_bench_explore_draws_the_paired_differences_beside_the_goal(tmp_path: Path) -> None:
    """One row per (world, baseline), as shares of the baseline's time; a single pair (no interval)
    is drawn too."""
    from explorl.cli.bench_explore import _plot_paired
    from explorl.experiments.stats import paired_differences

    def run(sel: str, seed: int, t: float) -> dict:
        return {"world": "w", "selector": sel, "seed": seed, "exploration_time": t, "completed": True}

    res = [run("a", k, 100.0 + k) for k in range(4)] + [run("b", k, 110.0 + 3 * k) for k in range(4)]
    res += [run("c", 0, 120.0)]
    diffs = paired_differences(res, "a")
    assert {d.baseline for d in diffs} == {"b", "c"}
    _plot_paired(diffs, tmp_path, "0-3")
    png = tmp_path / "paired.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000


def test_paired_differences_within_each_generator_of_a_world_set() -> None:
    """``heldout`` mixes four generators: each gets its own pairs (seed k of the set explores one
    generator only), named ``SET · GENERATOR``; a world of one kind (a map file, one generator's
    worlds) is not split again."""
    from explorl.experiments.stats import split_by_kind, world_kind

    assert world_kind("house:1003") == "house" and world_kind("office:0@44x36") == "office"
    assert world_kind("/maps/a:b/map.yaml") == "/maps/a:b/map.yaml" and world_kind("aws_house") == "aws_house"
    assert world_kind("C:\\maps\\x.yaml") == "C:\\maps\\x.yaml"

    def run(world: str, spec: str, sel: str, seed: int, t: float) -> dict:
        return {
            "world": world,
            "world_spec": spec,
            "selector": sel,
            "seed": seed,
            "exploration_time": t,
            "completed": True,
        }

    kinds = ["bookstore", "house", "maze", "office"]
    res = []
    for k in range(8):
        spec = f"{kinds[k % 4]}:{1000 + k}"
        res += [
            run("heldout", spec, "a", k, 300.0 + k),
            run("heldout", spec, "b", k, 300.0 + k + 10 * (k % 4)),
        ]
        res += [run("house:SEED", f"house:{k}", s, k, 400.0) for s in "ab"]
    split = split_by_kind(res)
    assert len(split) == 16 and {m["world"] for m in split} == {f"heldout · {g}" for g in kinds}
    diffs = {d.world: d for d in paired_differences(split, "a")}
    assert [diffs[f"heldout · {g}"].pairs for g in kinds] == [2, 2, 2, 2]
    # a minus b is -10 x (k mod 4) seed by seed: 0 s on the bookstore's seeds, -30 s on the office's
    assert [diffs[f"heldout · {g}"].diff_mean_s for g in kinds] == pytest.approx([0.0, -10.0, -20.0, -30.0])
    assert split_by_kind([m for m in res if m["world"] == "house:SEED"]) == []


def test_bench_explore_writes_the_per_generator_pairs(tmp_path: Path) -> None:
    """summary.json holds them as ``paired_by_generator`` and they are drawn beside ``paired.png``."""
    import json

    from explorl.cli.bench_explore import _write_explore
    from explorl.experiments.stats import split_by_kind

    def run(spec: str, sel: str, seed: int, t: float) -> dict:
        cc = {"t": [0.0, t], "coverage": [0.0, 0.96]}
        return {
            "world": "heldout",
            "world_spec": spec,
            "selector": sel,
            "seed": seed,
            "exploration_time": t,
            "completed": True,
            "budget": 900.0,
            "coverage_curve": cc,
        }

    res = [
        run(f"{g}:{1000 + k}", s, k, 300.0 + k + (5 if s == "b" else 0) * k)
        for k, g in enumerate(["house", "maze"] * 3)
        for s in "ab"
    ]
    kind = paired_differences(split_by_kind(res), "a")
    _write_explore(tmp_path, ["{}"], [], paired_differences(res, "a"), [], res, "0-5", kind)
    got = json.loads((tmp_path / "summary.json").read_text())["paired_by_generator"]
    assert sorted(d["world"] for d in got) == ["heldout · house", "heldout · maze"]
    assert [d["pairs"] for d in got] == [3, 3]
    for name in ("paired.png", "paired_by_generator.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
