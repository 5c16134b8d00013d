"""The ROS nodes against a real ROS master on a free loopback port, each node its own process.

Skipped without ROS (a laptop); with REQUIRE_ROS=1 (CI, after `.ci/run` installs Debian's ROS
packages) a missing ROS fails instead. Every process is killed with its process group at the end.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import xmlrpc.client
from collections.abc import Iterator
from pathlib import Path

import pytest

from ..worlds import two_rooms

pytestmark = pytest.mark.usefixtures("ros")

EXPLORL = str(Path(sys.executable).with_name("explorl"))
REPO = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Ros:
    """A private ROS master and the processes started against it."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.port = _free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        self.env = os.environ | {
            "ROS_MASTER_URI": self.uri,
            "ROS_IP": "127.0.0.1",
            "ROS_HOME": str(root / "home"),
            "ROS_LOG_DIR": str(root / "log"),
            "ROS_PACKAGE_PATH": str(REPO / "ros"),
            "PYTHONUNBUFFERED": "1",
        }
        self.env.pop("ROS_HOSTNAME", None)
        self.procs: list[tuple[subprocess.Popen[bytes], Path]] = []

    def start(self, name: str, *cmd: str) -> tuple[subprocess.Popen[bytes], Path]:
        log = self.root / f"{name}.log"
        with open(log, "wb") as fh:
            p = subprocess.Popen(
                cmd, env=self.env, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True
            )
        self.procs.append((p, log))
        return p, log

    def wait_master(self) -> None:
        proxy = xmlrpc.client.ServerProxy(self.uri)
        for _ in range(100):
            try:
                proxy.getSystemState("/test")
                proxy.setParam("/test", "/use_sim_time", True)
                return
            except OSError:
                time.sleep(0.1)
        raise RuntimeError(f"no ROS master at {self.uri}")

    def close(self) -> None:
        for p, _ in reversed(self.procs):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                    p.wait(5)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait(5)


@pytest.fixture
def ros_master(tmp_path: Path) -> Iterator[Ros]:
    ros = Ros(tmp_path)
    (tmp_path / "home").mkdir()
    (tmp_path / "log").mkdir()
    try:
        ros.start("master", shutil.which("rosmaster") or "/usr/bin/rosmaster", "--core", "-p", str(ros.port))
        ros.wait_master()
        yield ros
    finally:
        ros.close()


def _wait_while_progressing(p: subprocess.Popen, log: Path, stall_s: float, cap_s: float = 900.0) -> int:
    """Wait for ``p`` as long as it makes progress (its log grows: goals, outcomes, decisions), so a
    slow, loaded machine is not a failure; fail after ``stall_s`` without a new line, or ``cap_s``."""
    start = last = time.time()
    size = -1
    while True:
        try:
            return p.wait(2.0)
        except subprocess.TimeoutExpired:
            pass
        now_size = log.stat().st_size if log.exists() else 0
        if now_size != size:
            size, last = now_size, time.time()
        if time.time() - last > stall_s or time.time() - start > cap_s:
            pytest.fail(
                f"exploration over ROS made no progress for {time.time() - last:.0f} s "
                f"({time.time() - start:.0f} s in all):\n{log.read_text()[-3000:]}"
            )


def _explore(
    ros: Ros, small_map: Path, *sim_args: str, explore_args: tuple[str, ...] = (), timeout: float = 150.0
) -> tuple[dict, str, str]:
    ros.start(
        "sim", EXPLORL, "ros", "sim", f"_world:={small_map}", "_perfect_slam:=true", "_rate:=10", *sim_args
    )
    summary = ros.root / "summary.json"
    echo, echo_log = ros.start("echo", "/usr/bin/rostopic", "echo", "-n", "1", "/explorl_explore/markers")
    p, log = ros.start(
        "explore", EXPLORL, "ros", "explore", f"_summary:={summary}", "_stop_after_empty:=2", *explore_args
    )
    code = _wait_while_progressing(p, log, stall_s=timeout)
    assert code == 0, log.read_text()[-3000:]
    try:
        echo.wait(20)
    except subprocess.TimeoutExpired:
        pass
    return json.loads(summary.read_text()), log.read_text(), echo_log.read_text()


def test_a_small_world_is_explored_to_completion_over_ros(ros_master: Ros, small_map: Path) -> None:
    s, log, markers = _explore(ros_master, small_map)
    # the honest stop rule: no frontier left, or the ones left failed after their final sweep (a
    # frontier on an obstacle only the lidar sees; timing over ROS decides whether one is left)
    assert s["finished"] and s["stop_reason"] in ("no_frontiers", "frontiers_exhausted"), s
    # completion judged on the map: the last /map holds (nearly) all the free space of the world
    truth_free = two_rooms().truth.free_area_m2()
    assert s["map_free_m2"] >= 0.9 * truth_free, (s["map_free_m2"], truth_free)
    assert s["goals_sent"] >= 2 and s["reached"] >= 1, s
    assert s["markers_published"] >= s["decisions"] >= 2
    assert "exploration complete" in log
    # the empty decision before the stop (of two) turned the robot in place through move_base, as
    # the simulator's empty cycle does
    assert s["look_arounds"] >= 1 and s["empty"] >= 2, s
    # an independent subscriber saw the markers: frontier points, centroids, the goal
    assert 'ns: "frontiers"' in markers and 'ns: "centroids"' in markers and 'ns: "goal"' in markers


@pytest.mark.parametrize(
    ("arg", "counter"), [("_decide_every_s:=2.0", "redecisions"), ("_end_when_seen:=true", "seen")]
)
def test_the_node_re_decides_while_move_base_drives_and_ends_goals_it_has_seen(
    ros_master: Ros, small_map: Path, arg: str, counter: str
) -> None:
    """The opt-in cycle levers over ROS: goals under way re-decided (a new goal preempts the old one)
    or cancelled once their frontier is mapped, and the run still ends by the stop rule. (Coverage is
    not asserted: on this map the test's move_base refuses some goals sent while the robot is between
    rooms, a doorway its own lidar layer closes, and the run stops with those frontiers exhausted.)"""
    s, _, _ = _explore(ros_master, small_map, explore_args=(arg,))
    assert s["finished"] and s["stop_reason"] in ("no_frontiers", "frontiers_exhausted"), s
    assert s[counter] >= 1, s
    assert s["map_free_m2"] > 0.5 * two_rooms().truth.free_area_m2()


def test_explorb_runs_over_ros_on_the_published_pose_graph(ros_master: Ros, small_map: Path) -> None:
    """The simulator publishes its pose graph (std_msgs/Float64MultiArray, /explorl/pose_graph); the
    explore node's explorb decides on it instead of falling back to the nearest candidate."""
    echo, echo_log = ros_master.start(
        "graph_echo", "/usr/bin/rostopic", "echo", "-n", "1", "/explorl/pose_graph/layout"
    )
    s, _, _ = _explore(ros_master, small_map, explore_args=("_selector:=explorb",))
    assert s["finished"], s
    assert s["graph_decisions"] >= 1 and s["graph_decisions"] <= s["decisions"], s
    try:
        echo.wait(20)
    except subprocess.TimeoutExpired:
        pass
    layout = echo_log.read_text()
    for label in ("keyframes", "edges", "landmarks", "observations"):
        assert f'label: "{label}"' in layout, layout


def test_a_move_base_abort_triggers_the_retry_policy(ros_master: Ros, small_map: Path) -> None:
    s, log, _ = _explore(ros_master, small_map, "_abort_goals:=2")
    assert s["aborted"] >= 2 and s["retries"] >= 2, s
    assert s["finished"], s
    assert "aborted: no path to the goal" in log or "aborted" in log


def test_a_move_base_that_never_answers_gets_its_goal_cancelled(ros_master: Ros, small_map: Path) -> None:
    s, log, _ = _explore(ros_master, small_map, "_stall_goals:=1", explore_args=("_goal_timeout_s:=60",))
    assert s["timeouts"] == 1 and s["aborted"] >= 1, s
    assert "no result after 60 s; cancelled" in log
    assert s["finished"], s  # the node carried on and explored the rest


def test_bad_input_is_logged_and_the_node_stays_alive(ros_master: Ros) -> None:
    """No move_base at all, then a map message whose data does not match its size."""
    summary = ros_master.root / "summary.json"
    p, log = ros_master.start(
        "explore", EXPLORL, "ros", "explore", "_server_timeout_s:=1.0", f"_summary:={summary}"
    )
    deadline = time.time() + 30
    while "no action server" not in log.read_text() and time.time() < deadline:
        time.sleep(0.2)
    assert "move_base: no action server at 'move_base'" in log.read_text()
    bad = "{info: {width: 10, height: 10, resolution: 0.1, origin: {orientation: {w: 1.0}}}, data: [0, 0, 0]}"
    pub, _ = ros_master.start("pub", "/usr/bin/rostopic", "pub", "-1", "/map", "nav_msgs/OccupancyGrid", bad)
    pub.wait(30)
    deadline = time.time() + 20
    while "message dropped" not in log.read_text() and time.time() < deadline:
        time.sleep(0.2)
    text = log.read_text()
    assert "/map: message dropped: map: 3 cells for a 10 x 10 grid (100 expected)" in text, text[-2000:]
    assert p.poll() is None, "the node died on bad input"
    os.killpg(p.pid, signal.SIGINT)
    assert p.wait(15) == 0
    assert json.loads(summary.read_text())["bad_messages"] == 1


SIGNAL_DURING_XMLRPC = """
import os, signal, sys, time
from explorl.ros.env import add_ros_path, init_node
add_ros_path()
import rospy, rospy.core
init_node("explorl_signal_test", [])
rospy.get_param("/use_sim_time")  # the master's proxy is cached (rospy.logerr takes it the same way)
proxies = list(rospy.core._xmlrpc_cache.values())
for proxy in proxies:
    proxy._lock.acquire()  # the main thread inside an XML-RPC call, as in rospy.logerr
os.kill(os.getpid(), signal.SIGINT)
time.sleep(0.5)
print("handler returned", flush=True)
if sys.argv[1:] == ["again"]:  # the shutdown cannot finish (the lock is never released): a second signal
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(10)
    print("still running", flush=True)
for proxy in proxies:
    proxy._lock.release()
deadline = time.monotonic() + 10
while not rospy.is_shutdown() and time.monotonic() < deadline:
    time.sleep(0.05)
print("shut down" if rospy.is_shutdown() else "still up", flush=True)
"""


def test_a_signal_during_an_xmlrpc_call_shuts_the_node_down(ros_master: Ros) -> None:
    """rospy's own SIGINT handler unregisters from the master inside the handler; landing while the
    main thread held the master proxy's lock (every rospy.logerr takes it), it waited for itself and
    the node never exited (a CI run: 15 s, killed). :func:`explorl.ros.env.init_node` shuts down from
    a thread, so the handler returns and the node still ends."""
    p = subprocess.run(
        [sys.executable, "-c", SIGNAL_DURING_XMLRPC],
        env=ros_master.env, capture_output=True, text=True, timeout=30, start_new_session=True,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split("\n")[:2] == ["handler returned", "shut down"], (p.stdout, p.stderr[-2000:])


def test_a_second_signal_ends_a_node_whose_shutdown_hangs(ros_master: Ros) -> None:
    """The shutdown thread waits on a lock nobody releases (a master that no longer answers): a second
    SIGINT ends the process at once with 128 + 2, as a second Ctrl-C should."""
    p = subprocess.run(
        [sys.executable, "-c", SIGNAL_DURING_XMLRPC, "again"],
        env=ros_master.env, capture_output=True, text=True, timeout=30, start_new_session=True,
    )  # fmt: skip
    assert p.returncode == 130, (p.returncode, p.stdout, p.stderr[-2000:])
    assert p.stdout.split("\n")[:2] == ["handler returned", ""], p.stdout
    assert "signal 2 during the shutdown; exiting now" in p.stderr


def test_launch_files_parse_and_name_both_nodes(ros_master: Ros) -> None:
    for launch, nodes in (
        ("explore_sim.launch", ["/explorl_sim", "/explorl_explore"]),
        ("explore.launch", ["/explorl_explore"]),
    ):
        out = subprocess.run(
            ["/usr/bin/roslaunch", "--nodes", "explorl_ros", launch],
            env=ros_master.env,
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        ).stdout.split()
        assert out == nodes, launch


def test_no_master_and_a_bad_world_are_one_line_errors(ros_master: Ros) -> None:
    env = ros_master.env | {"ROS_MASTER_URI": f"http://127.0.0.1:{_free_port()}"}
    out = subprocess.run([EXPLORL, "ros", "sim"], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "no ROS master answers" in out.stderr + out.stdout and "Traceback" not in out.stderr
    out = subprocess.run(
        [EXPLORL, "ros", "sim", "_world:=no_such_world"],
        env=ros_master.env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "unknown world 'no_such_world'" in out.stderr + out.stdout
