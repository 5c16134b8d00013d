import json

import yaml
from typer.testing import CliRunner

from explorl.cli.main import app

runner = CliRunner()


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
        ["demo", "--help"],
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
