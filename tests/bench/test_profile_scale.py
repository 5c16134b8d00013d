"""``explorl bench profile`` and ``bench scale`` (issue 16): the stages add up to the wall time, the
scale run measures every size in a fresh process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from explorl.bench.profile import DECISION_STAGES, profile_episode
from explorl.cli.main import app
from explorl.core.config import SimConfig
from explorl.core.timing import collecting, stage
from explorl.sim.episode import EpisodeConfig, run_episode
from explorl.sim.plant import STEP_KINDS, Plant

runner = CliRunner()


def test_stages_cost_nothing_when_off_and_accumulate_when_on() -> None:
    with stage("x"):
        pass  # no profile: nothing is kept anywhere
    with collecting() as outer:
        with stage("a"), stage("b"):
            pass
        with collecting() as inner:
            with stage("a"):
                pass
        with stage("a"):
            pass
    assert set(outer) == {"a", "b"} and set(inner) == {"a"} and outer["a"] >= 0


def test_the_profile_adds_up_to_the_wall_time() -> None:
    p = profile_episode(EpisodeConfig(world="maze:2", selector="nearest", seed=0, budget_s=90))
    total = sum(s for _, _, s in p.rows)
    assert total == pytest.approx(p.wall_s, rel=1e-6)
    by = {name: s for _, name, s in p.rows}
    for name in DECISION_STAGES[:-1]:  # every decision stage ran (selection is ~0 for nearest)
        assert by[name] > 0, name
    assert by["iSAM2 updates"] > 0 and by["occupancy updates (depth scans, integration)"] > 0
    assert by["landmark camera (detections, noise)"] > 0 and by["read-backs of the whole solution"] > 0
    assert all(s >= -1e-3 for s in by.values()), by  # the subtracted rows are not negative
    assert p.decisions >= 1 and p.real_time_factor > 1
    # by kind of step: every step of the loop is one kind, and each kind ran
    kinds = {kind: (n, sec) for kind, n, sec in p.steps}
    assert list(kinds) == [*STEP_KINDS, "outside the plant"]
    n_steps = round(p.simulated_s / SimConfig().dt_s)
    assert sum(kinds[k][0] for k in STEP_KINDS) == kinds["outside the plant"][0] == n_steps
    assert all(n > 0 and sec > 0 for n, sec in kinds.values()), kinds
    # a keyframe step costs more than one that only integrates the odometry
    assert kinds["keyframe"][1] / kinds["keyframe"][0] > kinds["odometry only"][1] / kinds["odometry only"][0]


def test_the_kernels_profile_times_compiled_calls_and_gives_the_modules_back() -> None:
    """``--kernels``: every call from Python into a numba kernel is timed, under the kernel's own name,
    the compiled share stays within the wall time, and each module has its dispatcher back after."""
    from numba.core.registry import CPUDispatcher

    from explorl.bench.kernels import kernel_rows, timing_kernels
    from explorl.navigation import obstacle_layer
    from explorl.sensors import scans

    before = (scans.cast_fan, obstacle_layer._update)
    assert all(isinstance(d, CPUDispatcher) for d in before)
    p = profile_episode(EpisodeConfig(world="maze:2", selector="nearest", seed=0, budget_s=60), kernels=True)
    names = {name: (n, sec) for name, n, sec in p.kernels}
    assert "sensors.raycast.cast_fan" in names and "iSAM2 updates (gtsam)" in names
    assert names["sensors.raycast.cast_fan"][0] > 0 and names["iSAM2 updates (gtsam)"][0] > 0
    assert p.compiled_s is not None and 0 < p.compiled_s < p.wall_s
    assert (scans.cast_fan, obstacle_layer._update) == before  # the modules got their kernels back
    with timing_kernels() as times:
        assert scans.cast_fan is not before[0]
    assert scans.cast_fan is before[0]
    rows = kernel_rows({"a": [2.0, 0.5], "b": [1.0, 0.1], "c": [3.0, 0.2], "d": [0.0, 0.0]}, most=2)
    assert rows == [("a", 2, 0.5), ("c", 3, 0.2), ("the other 1 kernels", 1, 0.1)]
    assert times == {} or all(n == 0 for n, _ in times.values())
    r = runner.invoke(app, ["bench", "profile", "--world", "maze:2", "--budget", "30", "--kernels"])
    assert r.exit_code == 0, r.output
    assert "compiled code:" in r.output and "cast_fan" in r.output and "iSAM2 updates (gtsam)" in r.output


def test_steps_by_kind_follow_the_slam() -> None:
    """The keyframe steps are the SLAM's keyframes; with perfect localisation no frame is tracked
    between keyframes."""
    for perfect in (False, True):
        plants: list[Plant] = []
        cfg = EpisodeConfig(world="maze:2", selector="nearest", seed=0, budget_s=40, perfect_slam=perfect)
        res = run_episode(cfg, on_plant=plants.append)
        kinds = plants[0].step_kinds
        assert kinds["keyframe"][0] == res.slam.n_keyframes > 0
        assert (kinds["tracked frame"][0] == 0) == perfect, kinds
        assert sum(int(n) for n, _ in kinds.values()) == plants[0].k


def test_bench_profile_and_scale_from_the_command_line(tmp_path: Path) -> None:
    r = runner.invoke(
        app, ["bench", "profile", "--world", "maze:2", "--budget", "60", "--json", str(tmp_path / "p.json")]
    )
    assert r.exit_code == 0, r.output
    assert "dijkstra from the robot" in r.output and "iSAM2 updates" in r.output
    blocking = json.loads((tmp_path / "p.json").read_text())
    assert blocking["benchmark"] == "profile"
    assert "kind of step" in r.output
    assert [row[0] for row in blocking["steps"]] == [*STEP_KINDS, "outside the plant"]
    # the cycle the learned comparisons run in: re-deciding every 3 s decides more often
    args = ["bench", "profile", "--world", "maze:2", "--budget", "60", "--decide-every", "3"]
    r = runner.invoke(app, [*args, "--json", str(tmp_path / "p3.json")])
    assert r.exit_code == 0, r.output
    every3 = json.loads((tmp_path / "p3.json").read_text())
    assert "nearest [every 3 s]" in r.output and every3["label"] == "nearest [every 3 s]"
    assert every3["decisions"] > blocking["decisions"] and blocking["label"] == "nearest"
    r = runner.invoke(app, ["bench", "profile", "--world", "maze:2", "--decide-every", "0"])
    assert r.exit_code != 0 and "decide_every" in r.output
    args = [
        "bench",
        "scale",
        "--sizes",
        "8x6,12x10",
        "--budget",
        "30",
        "--jobs",
        "2",
        "--out",
        str(tmp_path / "s"),
    ]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    rows = json.loads((tmp_path / "s" / "scale.json").read_text())
    assert [row["world"] for row in rows] == ["office:0@8x6", "office:0@12x10"]
    assert rows[0]["free_m2"] < rows[1]["free_m2"] and all(row["peak_rss_mb"] > 50 for row in rows)
    assert (tmp_path / "s" / "scale.png").stat().st_size > 1000
    assert "cost per simulated second grows" in r.output
    assert "decisions within the issue's bars" in r.output or "decisions miss the issue's bars" in r.output
    r = runner.invoke(app, ["bench", "scale", "--generator", "castle", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1


def test_the_decision_verdict_names_the_worst_rows() -> None:
    from explorl.cli.bench import decision_verdict

    def row(world: str, med: float, p95: float) -> dict:
        return {"world": world, "decision_ms_median": med, "decision_ms_p95": p95}

    ok = [row("a", 5.0, 20.0), row("b", 19.9, 49.9)]
    assert decision_verdict(ok).startswith("decisions within the issue's bars")
    bad = [*ok, row("c", 25.0, 40.0), row("d", 10.0, 66.7)]
    line = decision_verdict(bad)
    assert "in 2 of 4 episodes" in line and "median 25.0 ms (c)" in line and "p95 66.7 ms (d)" in line
