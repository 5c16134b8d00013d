"""``explorl ros sim``: explorl's simulator as a ROS 1 robot (the exploration node is
:mod:`explorl.ros.explore_node`). Each node runs in its own process (``rospy.init_node`` works once
per process).

Parameters are private (``~name``); on the command line ROS's own ``_name:=value`` sets them, e.g.
``explorl ros explore _selector:=explore_lite _goal_timeout_s:=60``.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from explorl.ros.env import init_node, require_master, require_ros
from explorl.ros.pose_graph import TOPIC as GRAPH_TOPIC

SIM_DEFAULTS: dict[str, Any] = {
    "world": "aws_house",
    "seed": 0,
    "perfect_slam": False,
    "rate": 1.0,
    "publish_clock": True,
    "map_period_s": 1.0,
    "scan_period_s": 0.2,
    "abort_goals": 0,
    "stall_goals": 0,
    "map_frame": "map",
    "odom_frame": "odom",
    "robot_frame": "base_footprint",
    "duration_s": 0.0,
}
"""``explorl ros sim``'s parameters (``rate``: simulated seconds per wall second; ``duration_s`` 0 runs
until shut down; ``abort_goals``: abort the first N goals, to exercise a client's retry policy;
``stall_goals``: accept the next N goals and never answer them, as a hung move_base)"""


def _params(defaults: dict[str, Any]) -> dict[str, Any]:
    import rospy

    out = {}
    for k, d in defaults.items():
        v = rospy.get_param("~" + k, d)
        try:
            out[k] = (
                type(d)(v)
                if not isinstance(d, bool)
                else (v if isinstance(v, bool) else str(v).lower() == "true")
            )
        except (TypeError, ValueError):
            raise SystemExit(f"parameter ~{k}: expected {type(d).__name__}, got {v!r}") from None
    return out


def _stamp(t: float) -> Any:
    import rospy

    return rospy.Time.from_sec(t)


def _transform(parent: str, child: str, x: float, y: float, yaw: float, t: float) -> Any:
    from geometry_msgs.msg import TransformStamped

    from explorl.ros.convert import yaw_to_quaternion

    m = TransformStamped()
    m.header.stamp = _stamp(t)
    m.header.frame_id = parent
    m.child_frame_id = child
    m.transform.translation.x, m.transform.translation.y = x, y
    qx, qy, qz, qw = yaw_to_quaternion(yaw)
    m.transform.rotation.x, m.transform.rotation.y, m.transform.rotation.z, m.transform.rotation.w = (
        qx,
        qy,
        qz,
        qw,
    )
    return m


def grid_message(grid: Any, frame: str, t: float) -> Any:
    from nav_msgs.msg import OccupancyGrid

    from explorl.ros.convert import grid_to_fields, yaw_to_quaternion

    f = grid_to_fields(grid)
    m = OccupancyGrid()
    m.header.stamp = _stamp(t)
    m.header.frame_id = frame
    m.info.map_load_time = _stamp(t)
    m.info.resolution = f.resolution
    m.info.width, m.info.height = f.width, f.height
    m.info.origin.position.x, m.info.origin.position.y = f.origin.x, f.origin.y
    q = yaw_to_quaternion(f.origin.yaw)
    o = m.info.origin.orientation
    o.x, o.y, o.z, o.w = q
    m.data = f.data.tolist()
    return m


def run_sim_node(argv: list[str]) -> int:
    """``explorl ros sim``: publishes /map, /odom, /scan, tf and /clock, serves move_base."""
    require_ros()
    import actionlib
    import rospy
    import tf2_ros
    from move_base_msgs.msg import MoveBaseAction, MoveBaseFeedback
    from nav_msgs.msg import OccupancyGrid, Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Float64MultiArray

    from explorl.ros.convert import BadMessage, pose_from_parts, scan_to_fields, yaw_to_quaternion
    from explorl.sim.episode_config import EpisodeConfig
    from explorl.sim.sim_robot import SimRobot

    require_master()
    init_node("explorl_sim", argv)
    p = _params(SIM_DEFAULTS)
    cfg = EpisodeConfig(world=p["world"], seed=p["seed"], perfect_slam=p["perfect_slam"])
    try:
        robot = SimRobot(cfg, abort_goals=p["abort_goals"])
    except Exception as exc:  # a bad world spec: one line, non-zero exit
        rospy.logfatal(f"explorl ros sim: {exc}")
        return 2
    lock = threading.Lock()
    clock_pub = rospy.Publisher("/clock", Clock, queue_size=10) if p["publish_clock"] else None
    map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
    graph_pub = rospy.Publisher(GRAPH_TOPIC, Float64MultiArray, queue_size=1, latch=True)
    odom_pub = rospy.Publisher("/odom", Odometry, queue_size=10)
    scan_pub = rospy.Publisher("/scan", LaserScan, queue_size=5)
    tfb = tf2_ros.TransformBroadcaster()
    fr_map, fr_odom, fr_base = p["map_frame"], p["odom_frame"], p["robot_frame"]
    stalls = [0]

    def execute(goal: Any) -> None:
        tp = goal.target_pose
        try:
            g = pose_from_parts(
                tp.pose.position.x, tp.pose.position.y,
                tp.pose.orientation.x, tp.pose.orientation.y, tp.pose.orientation.z, tp.pose.orientation.w,
                what="move_base goal",
            )  # fmt: skip
        except BadMessage as exc:
            rospy.logerr(str(exc))
            server.set_aborted(text=str(exc))
            return
        if tp.header.frame_id not in ("", fr_map):
            server.set_aborted(text=f"move_base goal: frame {tp.header.frame_id!r}, expected {fr_map!r}")
            return
        stalls[0] += 1
        if stalls[0] <= p["stall_goals"]:  # a hung move_base: no feedback, no result, until cancelled
            while not rospy.is_shutdown() and not server.is_preempt_requested():
                time.sleep(0.02)
            server.set_preempted()
            return
        with lock:
            ok = robot.set_goal(g.x, g.y, g.yaw)
        if not ok:
            server.set_aborted(text="no path to the goal")
            return
        fb = MoveBaseFeedback()
        while not rospy.is_shutdown():
            with lock:
                state = robot.goal_state
                pose = robot.map_pose
            if server.is_preempt_requested():
                with lock:
                    robot.cancel()
                server.set_preempted()
                return
            if state == "reached":
                server.set_succeeded()
                return
            if state != "active":
                why = robot.last_outcome.value if state == "aborted" and robot.last_outcome else state
                server.set_aborted(text=f"goal {why}")
                return
            fb.base_position.header.frame_id = fr_map
            fb.base_position.pose.position.x, fb.base_position.pose.position.y = pose.x, pose.y
            server.publish_feedback(fb)
            time.sleep(0.02)

    server = actionlib.SimpleActionServer("move_base", MoveBaseAction, execute_cb=execute, auto_start=False)
    server.start()
    next_map = next_scan = 0.0
    wall0 = time.perf_counter()
    rospy.loginfo(f"explorl ros sim: {robot.world.name}, {p['rate']:g}x real time")
    while not rospy.is_shutdown():
        with lock:
            robot.step()
            t = robot.t
            mp, op = robot.map_pose, robot.odom_pose
            v, w = robot.velocity
            grid = robot.occupancy() if t >= next_map else None
            scan = robot.scan() if t >= next_scan else None
            graph = _graph_parts(robot.slam) if grid is not None else None
        if clock_pub is not None:
            clock_pub.publish(Clock(clock=_stamp(t)))
        # map -> odom is the SLAM correction of the odometry: map_pose = (map->odom) o odom_pose
        corr = mp.compose(op.inverse())
        tfb.sendTransform(
            [
                _transform(fr_map, fr_odom, corr.x, corr.y, corr.yaw, t),
                _transform(fr_odom, fr_base, op.x, op.y, op.yaw, t),
            ]
        )
        od = Odometry()
        od.header.stamp, od.header.frame_id, od.child_frame_id = _stamp(t), fr_odom, fr_base
        od.pose.pose.position.x, od.pose.pose.position.y = op.x, op.y
        q = yaw_to_quaternion(op.yaw)
        o = od.pose.pose.orientation
        o.x, o.y, o.z, o.w = q
        od.twist.twist.linear.x, od.twist.twist.angular.z = v, w
        odom_pub.publish(od)
        if grid is not None:
            next_map = t + p["map_period_s"]
            map_pub.publish(grid_message(grid, fr_map, t))
            if graph is not None:
                graph_pub.publish(graph_message(*graph))
        if scan is not None:
            next_scan = t + p["scan_period_s"]
            f = scan_to_fields(scan)
            sm = LaserScan()
            sm.header.stamp, sm.header.frame_id = _stamp(t), fr_base
            sm.angle_min, sm.angle_max, sm.angle_increment = f.angle_min, f.angle_max, f.angle_increment
            sm.range_min, sm.range_max = f.range_min, f.range_max
            sm.ranges = f.ranges.tolist()
            scan_pub.publish(sm)
        if p["duration_s"] > 0 and t >= p["duration_s"]:
            break
        lag = wall0 + t / p["rate"] - time.perf_counter()
        if lag > 0:
            time.sleep(lag)
    return 0


def _graph_parts(slam: Any) -> tuple[Any, ...]:
    """What the pose-graph message carries: every covisibility pair sharing >= 2 landmarks (the
    reader keeps its selector's threshold), each keyframe's landmarks, the landmarks."""
    ids, xy = slam.landmark_estimates()
    return slam.graph(2), slam.keyframe_landmark_lists(), ids, xy


def graph_message(graph: Any, keyframe_landmarks: Any, ids: Any, xy: Any) -> Any:
    """ExplORB's pose graph as a std_msgs/Float64MultiArray (the layout of :mod:`explorl.ros.pose_graph`)."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from explorl.ros.pose_graph import encode

    dims, data = encode(graph, keyframe_landmarks, ids, xy)
    m = Float64MultiArray()
    m.layout.dim = [
        MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in dims
    ]
    m.data = data.tolist()
    return m
