"""``explorl explore --bag``: the episode as a ROS 1 bag or a ROS 2 MCAP file (issue 15, item 8), read
back with ``rosbags`` and, for ROS 1, with Debian's ``python3-rosbag`` (the tool ROS users have)."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from explorl.cli.main import app

pytest.importorskip("rosbags", reason="--bag needs rosbags: pip install 'explorl[bag]' (`make setup` has it)")

from rosbags.highlevel import AnyReader

TOPICS = {
    "/map",
    "/tf",
    "/odom",
    "/scan",
    "/explorl/markers",
    "/explorl/goal",
    "/explorl/path",
    "/explorl/truth",
}
runner = CliRunner()


def _yaw(q) -> float:  # type: ignore[no-untyped-def]
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def _record(tmp: Path, suffix: str) -> tuple[Path, Path]:
    bag = tmp / f"run.{suffix}"
    out = tmp / "out"
    args = ["explore", "--world", "maze:2", "--budget", "40", "--bag", str(bag), "--out", str(out)]
    r = runner.invoke(app, [*args, "-w", str(tmp / "ws")])
    assert r.exit_code == 0, r.output
    assert f"to {bag}" in r.output
    return bag, out


@pytest.fixture(scope="module", params=["bag", "mcap"])
def recorded(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return _record(tmp_path_factory.mktemp(request.param), request.param)


def test_the_recording_reads_back_with_rosbags(recorded: tuple[Path, Path]) -> None:
    bag, out = recorded
    assert bag.is_file() and not [p for p in bag.parent.iterdir() if p.name.startswith(".explorl-bag-")]
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert set(counts) == TOPICS
        assert 78 <= counts["/tf"] <= 82 and counts["/scan"] == counts["/odom"] == counts["/tf"]  # 2 Hz, 40 s
        assert 38 <= counts["/map"] <= 42  # 1 Hz
        last_map = last_tf = None
        tf_poses = []
        for conn, stamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/map":
                last_map = msg
            elif conn.topic == "/tf":
                last_tf = msg
                tfs = {(t.header.frame_id, t.child_frame_id): t.transform for t in msg.transforms}
                a, b = tfs[("map", "odom")], tfs[("odom", "base_link")]
                pose = _compose(
                    (a.translation.x, a.translation.y, _yaw(a.rotation)),
                    (b.translation.x, b.translation.y, _yaw(b.rotation)),
                )
                tf_poses.append((stamp * 1e-9, pose))
            elif conn.topic == "/scan":
                assert len(msg.ranges) == 360 and msg.header.frame_id == "base_link"
    assert last_tf is not None and last_map is not None
    meta = json.loads((out / "metrics.json").read_text())
    assert last_map.info.resolution == pytest.approx(meta["config"]["slam"]["occupancy"]["resolution_m"])
    cells = np.asarray(last_map.data)
    assert cells.size == last_map.info.width * last_map.info.height and (cells == 0).sum() > 500
    # map -> odom -> base_link is the SLAM estimate the episode recorded (trajectory.csv, once a second)
    rows = {round(float(r["t_s"]), 1): r for r in csv.DictReader((out / "trajectory.csv").open())}
    matched = 0
    for t, (x, y, yaw) in tf_poses:
        r = rows.get(round(t, 1))
        if r is not None:
            matched += 1
            assert (x, y) == pytest.approx((float(r["est_x_m"]), float(r["est_y_m"])), abs=1e-3)
            assert math.remainder(yaw - float(r["est_yaw_rad"]), 2 * math.pi) == pytest.approx(0.0, abs=1e-3)
    assert matched >= 30


def test_debian_rosbag_reads_the_ros1_bag(tmp_path: Path) -> None:
    bag, _ = _record(tmp_path, "bag")
    code = (
        "import sys, rosbag, collections\n"
        "b = rosbag.Bag(sys.argv[1])\n"
        "n = collections.Counter(t for t, _, _ in b.read_messages())\n"
        "_, m, _ = next(b.read_messages(topics=['/map']))\n"
        "print(n['/tf'], n['/map'], m.info.width * m.info.height == len(m.data))\n"
    )
    if not Path("/usr/bin/python3").exists():
        pytest.skip("no system python3 for Debian's python3-rosbag")
    env = {**os.environ, "PYTHONPATH": "/usr/lib/python3/dist-packages"}
    p = subprocess.run(["/usr/bin/python3", "-c", code, str(bag)], capture_output=True, text=True, env=env)
    if p.returncode != 0 and "No module named 'rosbag'" in p.stderr:
        if os.environ.get("REQUIRE_ROS") == "1":
            pytest.fail(
                "REQUIRE_ROS=1 but Debian's python3-rosbag is not installed (apt-get install python3-rosbag)"
            )
        pytest.skip("Debian's python3-rosbag is not installed: apt-get install python3-rosbag (.ci/run does)")
    assert p.returncode == 0, p.stderr
    tf, maps, ok = p.stdout.split()
    assert 78 <= int(tf) <= 82 and 38 <= int(maps) <= 42 and ok == "True"


def test_a_bad_bag_name_is_refused_before_any_work(tmp_path: Path) -> None:
    r = runner.invoke(
        app, ["explore", "--world", "maze:2", "--bag", str(tmp_path / "run.db"), "-w", str(tmp_path)]
    )
    assert r.exit_code == 2 and "must end in .bag (ROS 1) or .mcap (ROS 2)" in r.output
    assert not (tmp_path / "explore").exists()
