"""``explorl ros explore``: the exploration node, for any ROS 1 robot with move_base.

It runs :class:`~explorl.ros.explorer.Explorer` (the shared decision cycle, ROS-free) on the maps,
poses and scans it receives, sends goals to move_base and publishes markers. Parameters are private
(``~name``), e.g. ``explorl ros explore _selector:=explore_lite _goal_timeout_s:=60``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import fields
from typing import Any

import numpy as np

from explorl.ros.env import init_node, require_master, require_ros


def _marker_array(specs: list[Any], frame: str, stamp: Any) -> Any:
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    kinds = {
        "points": Marker.POINTS,
        "spheres": Marker.SPHERE_LIST,
        "sphere": Marker.SPHERE,
        "line": Marker.LINE_STRIP,
    }
    arr = MarkerArray()
    clear = Marker()
    clear.action = Marker.DELETEALL
    arr.markers.append(clear)
    for s in specs:
        if len(s.points) == 0:
            continue
        m = Marker()
        m.header.frame_id, m.header.stamp = frame, stamp
        m.ns, m.id, m.type, m.action = s.ns, s.id, kinds[s.kind], Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = s.scale
        m.color = ColorRGBA(*s.color)
        if s.kind == "sphere":
            m.pose.position.x, m.pose.position.y = float(s.points[0, 0]), float(s.points[0, 1])
        else:
            m.points = [Point(float(x), float(y), 0.0) for x, y in s.points]
        arr.markers.append(m)
    return arr


def run_explore_node(argv: list[str]) -> int:
    """``explorl ros explore``: frontier exploration over /map and tf (or odometry), goals to move_base."""
    require_ros()
    import actionlib
    import rospy
    import tf2_ros
    from move_base_msgs.msg import MoveBaseAction
    from nav_msgs.msg import OccupancyGrid, Odometry
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Float64MultiArray
    from visualization_msgs.msg import MarkerArray

    from explorl.core.errors import ExplorlError
    from explorl.core.fileio import atomic_write_text
    from explorl.core.types import Pose2
    from explorl.ros.convert import BadMessage, grid_from_fields, pose_from_parts
    from explorl.ros.explorer import ExploreParams, Explorer, ScanObstacles

    require_master()
    init_node("explorl_explore", argv)
    defaults = ExploreParams()
    raw = {f.name: rospy.get_param("~" + f.name, getattr(defaults, f.name)) for f in fields(ExploreParams)}
    try:
        params = ExploreParams.from_mapping(raw)
        explorer = Explorer(params)
    except ExplorlError as exc:
        rospy.logfatal(f"explorl ros explore: {exc}")
        return 2
    state: dict[str, Any] = {
        "grid": None, "map_t": -math.inf, "odom_pose": None, "scan": None, "scan_t": -math.inf,
        "markers": 0, "look_arounds": 0, "goal_end_t": None,
        "obstacles": ScanObstacles(params.obstacle_layer),
    }  # fmt: skip

    def on_map(msg: Any) -> None:
        try:
            o = msg.info.origin
            q = o.orientation
            origin = pose_from_parts(o.position.x, o.position.y, q.x, q.y, q.z, q.w, what="map origin")
            state["grid"] = grid_from_fields(
                msg.info.width, msg.info.height, msg.info.resolution, origin, msg.data
            )
            state["map_t"] = msg.header.stamp.to_sec()
        except BadMessage as exc:
            explorer.stats.bad_messages += 1
            rospy.logerr(f"{params.map_topic}: message dropped: {exc}")

    def on_odom(msg: Any) -> None:
        p_ = msg.pose.pose
        try:
            q = p_.orientation
            state["odom_pose"] = pose_from_parts(
                p_.position.x, p_.position.y, q.x, q.y, q.z, q.w, what="odometry"
            )
        except BadMessage as exc:
            explorer.stats.bad_messages += 1
            rospy.logerr(f"{params.odom_topic}: message dropped: {exc}")

    def on_scan(msg: Any) -> None:
        if not (math.isfinite(msg.angle_min) and math.isfinite(msg.angle_increment)):
            explorer.stats.bad_messages += 1
            rospy.logerr(f"{params.scan_topic}: message dropped: scan angles not finite")
            return
        if not math.isfinite(msg.range_max):
            explorer.stats.bad_messages += 1
            rospy.logerr(f"{params.scan_topic}: message dropped: range_max not finite")
            return
        state["scan"] = (msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max, msg.ranges)
        state["scan_t"] = msg.header.stamp.to_sec()

    def on_graph(msg: Any) -> None:
        try:
            explorer.set_graph([(d.label, d.size, d.stride) for d in msg.layout.dim], msg.data)
        except BadMessage as exc:
            explorer.stats.bad_messages += 1
            rospy.logerr(f"{params.graph_topic}: message dropped: {exc}")

    rospy.Subscriber(params.map_topic, OccupancyGrid, on_map, queue_size=1)
    if params.graph_topic and explorer.selector.needs_graph:
        rospy.Subscriber(params.graph_topic, Float64MultiArray, on_graph, queue_size=1)
    if params.scan_topic:
        rospy.Subscriber(params.scan_topic, LaserScan, on_scan, queue_size=1)
    buf = tf2_ros.Buffer()
    tf2_ros.TransformListener(buf)
    if params.pose_source == "odom":
        rospy.Subscriber(params.odom_topic, Odometry, on_odom, queue_size=1)
    markers = rospy.Publisher("~markers", MarkerArray, queue_size=1, latch=True)
    client = actionlib.SimpleActionClient(params.move_base, MoveBaseAction)

    def robot_pose() -> Pose2 | None:
        if params.pose_source == "odom":
            return state["odom_pose"]
        try:
            tr = buf.lookup_transform(
                params.global_frame, params.robot_frame, rospy.Time(0), rospy.Duration(1.0)
            )
        except (
            tf2_ros.LookupException,
            tf2_ros.ConnectivityException,
            tf2_ros.ExtrapolationException,
        ) as exc:
            rospy.logwarn_throttle(5.0, f"tf {params.global_frame} -> {params.robot_frame}: {exc}")
            return None
        t_, r_ = tr.transform.translation, tr.transform.rotation
        try:
            return pose_from_parts(t_.x, t_.y, r_.x, r_.y, r_.z, r_.w, what="tf")
        except BadMessage as exc:
            explorer.stats.bad_messages += 1
            rospy.logerr(f"tf {params.global_frame} -> {params.robot_frame}: {exc}")
            return None

    def summary() -> None:
        if params.summary:
            grid = state["grid"]
            out = explorer.stats.as_dict() | {
                "markers_published": state["markers"],
                "look_arounds": state["look_arounds"],
                "graph_decisions": explorer.graph_decisions,
                "t": rospy.get_time(),
                "map_free_m2": None if grid is None else round(grid.free_area_m2(), 3),
            }
            atomic_write_text(params.summary, json.dumps(out, indent=2) + "\n")

    rospy.on_shutdown(summary)
    try:
        return _explore_loop(params, explorer, state, client, robot_pose, markers, summary)
    except rospy.ROSInterruptException:
        return 0


SCAN_MAX_AGE_S = 1.0
"""a scan older than this is not added to the obstacle layer (it was taken somewhere else)"""


def _server_ready(client: Any) -> bool:
    """The action server has sent a status and listens to our goals (actionlib's own test, without
    its ROS-time timeout, which never expires when /use_sim_time is set and no /clock runs)."""
    ac = client.action_client
    return ac.last_status_msg is not None and ac.pub_goal.get_num_connections() > 0


def _explore_loop(
    params: Any,
    explorer: Any,
    state: dict[str, Any],
    client: Any,
    robot_pose: Any,
    markers: Any,
    summary: Any,
) -> int:
    import rospy

    t_wait = time.monotonic()
    while not rospy.is_shutdown() and not _server_ready(client):
        if time.monotonic() - t_wait >= params.server_timeout_s:
            rospy.logerr(
                f"move_base: no action server at {params.move_base!r} after {params.server_timeout_s:g} s; "
                "still waiting"
            )
            t_wait = time.monotonic()
        time.sleep(0.05)
    while not rospy.is_shutdown():
        grid, pose = state["grid"], robot_pose()
        if grid is None or pose is None:
            rospy.logwarn_throttle(5.0, "waiting for a map and the robot pose")
            time.sleep(0.1)
            continue
        end = state["goal_end_t"]
        if end is not None and state["map_t"] < end and rospy.get_time() < end + params.map_wait_s:
            time.sleep(0.02)  # the map that saw the goal's end is on its way
            continue
        state["goal_end_t"] = None
        d = explorer.decide(grid, pose, rospy.get_time(), _obstacles(state, pose))
        _publish_markers(params, state, markers, d)
        if d is None:
            if explorer.finished:
                rospy.loginfo(
                    f"exploration complete: {explorer.stats.goals_sent} goals, "
                    f"{explorer.stats.reached} reached, "
                    f"{explorer.stats.aborted} aborted"
                )
                summary()
                return 0
            if params.empty_turn_rad > 0:
                state["look_arounds"] += _look_around(params, client, pose)
                state["goal_end_t"] = rospy.get_time()  # the next decision waits for a map after it
            else:
                rospy.sleep(rospy.Duration(params.empty_wait_s))
            continue
        client.send_goal(_goal_message(params, d, pose))
        result = _follow(params, explorer, state, client, robot_pose, markers, d)
        if rospy.is_shutdown():
            break
        if result:
            explorer.outcome(result, robot_pose() or pose)
        state["goal_end_t"] = rospy.get_time()
    return 0


GOAL_CHECK_S = 0.5
"""while move_base drives, the node checks the goal this often when it re-decides or ends goals that
were seen (the simulator's lidar rate)"""


def _follow(
    params: Any, explorer: Any, state: dict[str, Any], client: Any, robot_pose: Any, markers: Any, d: Any
) -> str:
    """Wait for the goal's result: 'reached', 'aborted', 'timeout' (no result in ``goal_timeout_s``),
    'seen' (cancelled, its frontier was mapped), or '' (cancelled: a re-decision found no candidate).
    A re-decision that picks another goal sends it (move_base preempts the old one)."""
    import rospy
    from actionlib_msgs.msg import GoalStatus

    checks = explorer.decide_every_s is not None or params.end_when_seen
    ticks = checks or params.obstacle_layer  # the layer takes the scans while move_base drives
    t_sent, sent = rospy.get_time(), d.goal  # the goal move_base is driving to
    while True:
        left = params.goal_timeout_s - (rospy.get_time() - t_sent)
        if left <= 0:
            client.cancel_goal()
            rospy.logwarn(
                f"goal ({d.goal[0]:.2f}, {d.goal[1]:.2f}): no result after {params.goal_timeout_s:g} s; "
                "cancelled"
            )
            return "timeout"
        done = client.wait_for_result(rospy.Duration(min(GOAL_CHECK_S, left) if ticks else left))
        if rospy.is_shutdown():
            return ""
        if done:
            if client.get_state() == GoalStatus.SUCCEEDED:
                return "reached"
            rospy.logwarn(f"goal ({d.goal[0]:.2f}, {d.goal[1]:.2f}) aborted: {client.get_goal_status_text()}")
            return "aborted"
        grid, pose = state["grid"], robot_pose()
        if grid is None or pose is None:
            continue
        _obstacles(state, pose)  # the layer takes the latest scan
        if not checks:
            continue
        if explorer.goal_seen(grid):
            client.cancel_goal()
            return "seen"
        now = rospy.get_time()
        if explorer.redecision_due(grid, now):
            new = explorer.decide(grid, pose, now, _obstacles(state, pose), under_way=sent)
            _publish_markers(params, state, markers, new)
            if new is None:
                client.cancel_goal()
                explorer.drop_goal(pose, now)
                return ""
            if not explorer.kept:
                client.send_goal(_goal_message(params, new, pose))
                t_sent, sent = now, new.goal
            d = new


def _obstacles(state: dict[str, Any], pose: Any) -> np.ndarray | None:
    """The costmap's obstacle points in the map frame (:class:`~explorl.ros.explorer.ScanObstacles`),
    the latest scan added first when it is recent enough to have been taken here."""
    import rospy

    obstacles = state["obstacles"]
    fresh = state["scan"] is not None and rospy.get_time() - state["scan_t"] <= SCAN_MAX_AGE_S
    if fresh and state["grid"] is not None:
        obstacles.add(state["grid"], pose, state["scan"], state["scan_t"])  # checked on receipt
    out: np.ndarray | None = obstacles.points(state["grid"], fresh)
    return out


def _publish_markers(params: Any, state: dict[str, Any], markers: Any, d: Any) -> None:
    import rospy

    from explorl.ros.convert import exploration_markers

    specs = exploration_markers(
        np.zeros((0, 2)) if d is None else d.candidates.frontier_xy,
        np.zeros((0, 2))
        if d is None
        else np.array([c.centroid for c in d.candidates.candidates]).reshape(-1, 2),
        None if d is None else d.goal,
        None if d is None else d.hallucinated,
    )
    markers.publish(_marker_array(specs, params.global_frame, rospy.Time.now()))
    state["markers"] += 1


def _goal_message(params: Any, d: Any, pose: Any) -> Any:
    """move_base's goal: the candidate's reachable goal, facing its frontier."""
    return _pose_goal(params, float(d.goal[0]), float(d.goal[1]), d.look_yaw(pose))


def _pose_goal(params: Any, x: float, y: float, yaw: float) -> Any:
    import rospy
    from move_base_msgs.msg import MoveBaseGoal

    goal = MoveBaseGoal()
    goal.target_pose.header.frame_id = params.global_frame
    goal.target_pose.header.stamp = rospy.Time.now()
    goal.target_pose.pose.position.x, goal.target_pose.pose.position.y = x, y
    goal.target_pose.pose.orientation.z, goal.target_pose.pose.orientation.w = (
        math.sin(yaw / 2),
        math.cos(yaw / 2),
    )
    return goal


def _look_around(params: Any, client: Any, pose: Any) -> int:
    """The empty cycle's turn in place: a move_base goal at the robot's position, ``empty_turn_rad``
    counter-clockwise; 1 when move_base reports it done, else 0 (logged; the run goes on)."""
    import rospy
    from actionlib_msgs.msg import GoalStatus

    client.send_goal(_pose_goal(params, pose.x, pose.y, pose.yaw + params.empty_turn_rad))
    if not client.wait_for_result(rospy.Duration(params.goal_timeout_s)):
        client.cancel_goal()
        if not rospy.is_shutdown():
            rospy.logwarn(f"look-around: no result after {params.goal_timeout_s:g} s; cancelled")
        return 0
    if client.get_state() != GoalStatus.SUCCEEDED:
        rospy.logwarn(f"look-around: move_base did not turn: {client.get_goal_status_text()}")
        return 0
    return 1
