import json

import yaml
from typer.testing import CliRunner

from explorl.cli.main import app

runner = CliRunner()
BENCH_HOUSE_NEAREST = "bench explore --worlds aws_house --selectors nearest --seeds 0 --jobs 1".split()


def test_every_command_has_help():
    for args in (
        ["--help"],
        ["maps", "--help"],
        ["maps", "list", "--help"],
        ["maps", "show", "--help"],
        ["maps", "export", "--help"],
        ["maps", "import", "--help"],
        ["bench", "--help"],
        ["bench", "sensors", "--help"],
        ["drive", "--help"],
        ["explore", "--help"],
        ["bench", "explore", "--help"],
        ["demo", "--help"],
        ["slam", "--help"],
        ["bench", "slam", "--help"],
    ):
        result = runner.invoke(app, args)
        assert result.exit_code == 0, (args, result.output)
        assert "Usage" in result.output


def test_maps_show_export_import(tmp_path):
    ws = tmp_path / "ws"
    r = runner.invoke(app, ["maps", "show", "maze:2", "--out", str(tmp_path / "maze.png"), "-w", str(ws)])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "maze.png").stat().st_size > 1000
    r = runner.invoke(app, ["maps", "export", "maze:2", "--out", str(tmp_path / "exp"), "-w", str(ws)])
    assert r.exit_code == 0, r.output
    meta = yaml.safe_load((tmp_path / "exp" / "map.yaml").read_text())
    assert meta["resolution"] == 0.05 and meta["mode"] == "trinary"
    r = runner.invoke(
        app, ["maps", "import", str(tmp_path / "exp" / "map.yaml"), "--name", "mymaze", "-w", str(ws)]
    )
    assert r.exit_code == 0, r.output
    assert "mymaze" in json.loads((ws / "maps.json").read_text())
    r = runner.invoke(app, ["maps", "list", "-w", str(ws)])
    assert r.exit_code == 0 and "mymaze" in r.output and "aws_house" in r.output


def test_bad_map_gets_one_line_error(tmp_path):
    bad = tmp_path / "map.yaml"
    bad.write_text("image: map.pgm\nresolution: -1\norigin: [0, 0, 0]\n")
    r = runner.invoke(app, ["maps", "import", str(bad), "-w", str(tmp_path / "ws")])
    assert r.exit_code == 2
    assert "resolution" in r.output and str(bad) in r.output.replace("\n", "")
    assert not (tmp_path / "ws" / "maps.json").exists()
    r = runner.invoke(app, ["maps", "show", "atlantis", "--out", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and "unknown world" in r.output


def test_drive_and_bench(tmp_path):
    r = runner.invoke(
        app, ["drive", "--world", "aws_house", "--seconds", "30", "--gif", "--out", str(tmp_path / "d")]
    )
    assert r.exit_code == 0, r.output
    assert (tmp_path / "d" / "drive.gif").exists() and (tmp_path / "d" / "trajectory.png").exists()
    lines = (tmp_path / "d" / "trajectory.csv").read_text().splitlines()
    assert len(lines) == 301 and lines[0].startswith("t_s,")
    r = runner.invoke(app, ["bench", "sensors", "--seconds", "0.2", "--json", str(tmp_path / "b.json")])
    assert r.exit_code == 0, r.output
    figures = json.loads((tmp_path / "b.json").read_text())
    assert figures["depth_scans_per_s"] > 0 and figures["lidar_scans_per_s"] > 0


def test_slam_command_writes_map_graph_and_scores(tmp_path):
    out = tmp_path / "slam"
    r = runner.invoke(app, ["slam", "--world", "aws_house", "--duration", "60", "--out", str(out)])
    assert r.exit_code == 0, r.output
    for name in ("map.png", "graph.png", "map.yaml", "map.pgm", "slam.json"):
        assert (out / name).stat().st_size > 100, name
    scores = json.loads((out / "slam.json").read_text())
    assert scores["mode"] == "slam" and scores["keyframes"] > 10
    assert scores["ate_m"] < scores["odometry_ate_m"]
    meta = yaml.safe_load((out / "map.yaml").read_text())
    assert meta["resolution"] == 0.1


def test_slam_command_rejects_a_bad_world(tmp_path):
    r = runner.invoke(app, ["slam", "--world", "no_such_world", "--out", str(tmp_path)])
    assert r.exit_code == 2
    assert "no_such_world" in r.output


def test_bench_slam_json(tmp_path):
    r = runner.invoke(app, ["bench", "slam", "--duration", "30", "--json", str(tmp_path / "b.json")])
    assert r.exit_code == 0, r.output
    data = json.loads((tmp_path / "b.json").read_text())
    assert data["benchmark"] == "slam"
    assert data["slam"]["keyframes"] > 5 and data["perfect"]["mode"] == "perfect"
    assert data["full_rebuild_ms"] > 0


def test_explore_writes_metrics_map_trajectory_and_gif(tmp_path):
    out = tmp_path / "ep"
    r = runner.invoke(
        app, ["explore", "--world", "aws_house", "--budget", "40", "--gif", "--out", str(out), "--seed", "2"]
    )
    assert r.exit_code == 0, r.output
    m = json.loads((out / "metrics.json").read_text())
    assert m["exploration_time"] == 40.0 and m["selector"] == "nearest" and m["seed"] == 2
    assert 0.0 < m["coverage_free"] < 1.0
    for name in ("map.png", "map.yaml", "map.pgm", "trajectory.csv", "explore.gif"):
        assert (out / name).stat().st_size > 100, name
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,coverage") and len(rows) > 30


def test_no_obstacle_layer_reaches_the_episode_config_and_the_bench_label(tmp_path):
    """``--no-obstacle-layer`` runs the costmap of the latest scan only (stored in the episode's
    config), and the bench says so over its table; the default keeps the layer."""
    runs = {}
    for flag in ([], ["--no-obstacle-layer"]):
        out = tmp_path / ("latest" if flag else "layer")
        r = runner.invoke(
            app,
            [
                "explore",
                "--world",
                "aws_house",
                "--budget",
                "200",
                "--perfect-slam",
                "--out",
                str(out),
                *flag,
            ],
        )
        assert r.exit_code == 0, r.output
        runs[bool(flag)] = json.loads((out / "metrics.json").read_text())
    assert runs[False]["config"]["navigation"]["obstacle_layer"] is True
    assert runs[True]["config"]["navigation"]["obstacle_layer"] is False
    args = [*BENCH_HOUSE_NEAREST, "--budget", "30", "--no-obstacle-layer", "--out", str(tmp_path / "b")]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "the latest lidar scan as the costmap's obstacles" in r.output


def test_explore_rejects_an_unknown_selector(tmp_path):
    r = runner.invoke(app, ["explore", "--selector", "oracle", "--out", str(tmp_path)])
    assert r.exit_code == 2
    assert "selector: unknown 'oracle'" in r.output


def test_bench_explore_small(tmp_path):
    r = runner.invoke(app, [*BENCH_HOUSE_NEAREST, "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    lines = (tmp_path / "b" / "results.jsonl").read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["selector"] == "nearest"
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())["summary"]
    assert summary[0]["runs"] == 1
    assert (tmp_path / "b" / "coverage_aws_house.png").stat().st_size > 1000


def test_bench_explore_runs_every_selector_on_each_candidate_set(tmp_path):
    args = ["bench", "explore", "--worlds", "maze:2", "--selectors", "nearest", "--seeds", "0", "--jobs", "1"]
    r = runner.invoke(
        app, [*args, "--candidates", "own,components", "--budget", "60", "--out", str(tmp_path)]
    )
    assert r.exit_code == 0, r.output
    summary = json.loads((tmp_path / "summary.json").read_text())["summary"]
    assert {s["selector"] for s in summary} == {"nearest", "nearest [components]"}, summary
    r = runner.invoke(app, [*args, "--candidates", "voronoi", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "--candidates" in r.output


def test_bench_explore_runs_every_selector_in_each_decision_cycle(tmp_path):
    args = ["bench", "explore", "--worlds", "maze:2", "--selectors", "nearest,learned", "--seeds", "0"]
    r = runner.invoke(
        app,
        [*args, "--jobs", "1", "--candidates", "components", "--cycles", "own,3", "--budget", "60",
         "--paired", "learned", "--out", str(tmp_path)],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    out = json.loads((tmp_path / "summary.json").read_text())
    names = {s["selector"] for s in out["summary"]}
    assert names == {
        "nearest [components]",
        "nearest [components, every 3 s]",
        "learned [components]",
        "learned [components, every 3 s]",
    }, names
    assert {d["selector"] for d in out["paired"]} == {"learned [components]"}  # its own cycle
    assert (tmp_path / "paired.png").read_bytes()[:4] == b"\x89PNG"  # the paired differences drawn
    runs = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    decisions = {m["selector"]: m["decisions"] for m in runs}
    assert decisions["nearest [components, every 3 s]"] > decisions["nearest [components]"]
    # a set and cycle named in --paired; a selector that was not run is refused before any episode
    r = runner.invoke(
        app,
        [*args, "--jobs", "1", "--candidates", "components", "--cycles", "blocking,3", "--budget", "30",
         "--paired", "learned [components, blocking]", "--out", str(tmp_path / "b")],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    paired = json.loads((tmp_path / "b" / "summary.json").read_text())["paired"]
    assert {d["selector"] for d in paired} == {"learned [components, blocking]"}
    r = runner.invoke(app, [*args, "--paired", "oracle [components]", "--out", str(tmp_path / "c")])
    assert r.exit_code == 2 and "'oracle' is not among --selectors" in r.output


def test_bench_explore_decisions_reports_score_against_distance(tmp_path):
    """--decisions: the distance-score table for the selectors that score candidates (not nearest),
    beside the original's logs; a bad ExplORB option is a one-line error before any episode."""
    args = ["bench", "explore", "--worlds", "aws_house", "--seeds", "0", "--jobs", "1", "--budget", "150"]
    sel = "explorb_original,nearest"
    r = runner.invoke(app, [*args, "--selectors", sel, "--decisions", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    rows = json.loads((tmp_path / "summary.json").read_text())["distance_score"]
    assert [d["selector"] for d in rows] == ["explorb_original"]
    assert rows[0]["decisions"] >= 1 and -1.0 <= rows[0]["spearman_euclid"] <= 1.0
    assert "original's logs" in r.output and "-0.40" in r.output
    r = runner.invoke(app, [*args, "--selectors", "explorb:n_min=lots", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "'lots' is not an integer" in r.output
    assert len(r.output.strip().splitlines()) == 1


def test_bench_explore_rejects_bad_seeds(tmp_path):
    r = runner.invoke(app, ["bench", "explore", "--seeds", "a-b", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "--seeds" in r.output


def test_explore_any_map_server_yaml(tmp_path):
    r = runner.invoke(app, ["maps", "export", "house:3", "--out", str(tmp_path / "m")])
    assert r.exit_code == 0, r.output
    out = tmp_path / "ep"
    r = runner.invoke(
        app, ["explore", "--world", str(tmp_path / "m" / "map.yaml"), "--budget", "30", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    m = json.loads((out / "metrics.json").read_text())
    assert m["exploration_time"] == 30.0 and m["coverage_free"] > 0.0


def test_start_and_budget_on_explore_experiment_and_bench(tmp_path):
    from explorl.world.registry import load_world

    r = runner.invoke(app, ["maps", "export", "house:3", "--out", str(tmp_path / "m")])
    assert r.exit_code == 0, r.output
    yaml_path = str(tmp_path / "m" / "map.yaml")
    # without --start a map file explores from its default start, printed and recorded
    r = runner.invoke(app, ["explore", "--world", yaml_path, "--budget", "20", "--out", str(tmp_path / "a")])
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert m["start_source"] == "default" and "start" in r.output.lower()
    sp = load_world(yaml_path).spawn
    given = f"{sp.x:.2f},{sp.y:.2f},1.0"
    args = ["explore", "--world", yaml_path, "--start", given, "--budget", "20", "--out", str(tmp_path / "b")]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert m["start_source"] == "given" and m["start"][2] == 1.0 and m["budget"] == 20.0
    # a start in a wall, or not a pose, is one line naming --start / start, exit 2
    for cmd in (
        ["explore", "--world", yaml_path, "--start", "-500,-500", "--out", str(tmp_path / "c")],
        ["experiment", "--world", yaml_path, "--start", "-500,-500", "-w", str(tmp_path / "ws")],
        ["bench", "explore", "--worlds", yaml_path, "--start", "1,x", "--out", str(tmp_path / "d")],
    ):
        r = runner.invoke(app, cmd)
        assert r.exit_code == 2 and "start" in r.output, (cmd, r.output)


def test_errors_print_literally_names_stay_in_the_workspace_and_failed_episodes_exit_1(tmp_path):
    ws = str(tmp_path / "ws")
    # a file name with Rich markup in it is printed as it is, in one line, exit 2
    r = runner.invoke(app, ["explore", "--world", "x[/bold].yaml", "-w", ws])
    assert r.exit_code == 2 and "x[/bold].yaml" in r.output and "Traceback" not in r.output
    # a map name that would leave the workspace is refused before anything is written
    r = runner.invoke(app, ["maps", "export", "house:3", "--out", str(tmp_path / "m")])
    assert r.exit_code == 0, r.output
    yaml_path = str(tmp_path / "m" / "map.yaml")
    r = runner.invoke(app, ["maps", "import", yaml_path, "--name", "../../evil", "-w", ws])
    assert r.exit_code == 2 and "map name" in r.output
    assert not (tmp_path / "ws" / "maps.json").exists()
    r = runner.invoke(app, ["experiment", "--world", "maze:2", "--name", "..", "--rounds", "1", "-w", ws])
    assert r.exit_code == 2 and "experiment name" in r.output
    # episodes that fail are stored with their traceback, and the command exits 1 after the report
    r = runner.invoke(
        app,
        ["experiment", "--world", "maze:2", "--selectors", "nearest", "--rounds", "1", "--first-seed", "-5",
         "--budget", "30", "--workers", "1", "-w", ws],
    )  # fmt: skip
    assert r.exit_code == 1 and "1 of 1 episodes failed" in r.output, r.output


def test_ctrl_c_is_one_line_and_exit_130(capsys):
    import pytest
    import typer

    from explorl.cli.common import user_errors

    with pytest.raises(typer.Exit) as info:
        with user_errors():
            raise KeyboardInterrupt
    assert info.value.exit_code == 130
    assert "interrupted" in capsys.readouterr().err


def test_train_online_search_writes_a_model_that_explores(tmp_path):
    out = tmp_path / "learned"
    args = ["train-online", "--generations", "1", "--popsize", "2", "--worlds-per-generation", "1"]
    args += ["--worlds", "maze", "--jobs", "1", "--size-range", "1-1", "--out", str(out)]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "decisions/s" in r.output and "policy search from" in r.output
    assert "search gen 1/1  model vs start" in r.output  # not a terminal: a line per generation
    for name in ("model.json", "model.json.sha256", "search.json", "search.png"):
        assert (out / name).stat().st_size > 50, name
    ep = tmp_path / "ep"
    model = f"learned:{out / 'model.json'}"
    r = runner.invoke(
        app, ["explore", "--world", "maze:2", "--selector", model, "--budget", "60", "--out", str(ep)]
    )
    assert r.exit_code == 0, r.output
    m = json.loads((ep / "metrics.json").read_text())
    assert m["selector"] == "learned:model.json" and m["decisions"] >= 1
    r = runner.invoke(app, ["train-online", "--size-range", "big", "--out", str(out)])
    assert r.exit_code == 2 and "--size-range" in r.output
    r = runner.invoke(app, ["train-online", "--run-every", "0", "--out", str(out)])
    assert r.exit_code == 2 and "--run-every: a positive period" in r.output


def test_train_online_clean_slam_reaches_the_search_as_slam_on_without_noise(tmp_path, monkeypatch):
    import explorl.cli.train as train_cli

    seen = []
    monkeypatch.setattr(train_cli, "_train_search", lambda cfg, folder: seen.append(cfg))
    for flags in ([], ["--slam"], ["--clean-slam"], ["--perfect-slam", "--clean-slam"]):
        r = runner.invoke(app, ["train-online", *flags, "--out", str(tmp_path)])
        assert r.exit_code == 0, r.output
    assert [(c.perfect_slam, c.clean_slam) for c in seen] == [
        (True, False),
        (False, False),
        (False, True),
        (False, True),
    ]


def test_experiment_refuses_an_unknown_cnn_model_before_running_anything(tmp_path):
    ws = tmp_path / "ws"
    args = ["experiment", "--world", "maze:1", "--selectors", "nearest", "--rounds", "1", "--budget", "5"]
    r = runner.invoke(app, [*args, "--cnn-similarity", "foo", "-w", str(ws)])
    assert r.exit_code == 2 and "--cnn-similarity: unknown 'foo'" in r.output
    assert not (ws / "explorl.db").exists()  # nothing ran


def test_a_damaged_store_and_an_unwritable_workspace_are_one_line(tmp_path):
    from explorl.store.db import DecisionRow, Store

    ws = tmp_path / "ws"
    with Store(ws / "explorl.db") as store:
        for _ in range(40):
            store.add_episode(
                world="w", selector="s", dataset="d", decisions=[DecisionRow(1.0, 0, 0, 0, (), 0)] * 30
            )
        store._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    with open(ws / "explorl.db", "r+b") as fh:  # a page in the middle overwritten
        fh.seek(4096 * 4)
        fh.write(b"\xde\xad" * 2000)
    r = runner.invoke(app, ["dataset", "stats", "-w", str(ws)])
    assert r.exit_code == 2 and "store is damaged" in r.output and len(r.output.strip().splitlines()) <= 2
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    r = runner.invoke(app, ["explore", "--world", "maze:1", "--budget", "5", "--out", str(blocker / "ep")])
    assert r.exit_code == 2 and "a_file" in r.output and "Traceback" not in r.output, r.output
