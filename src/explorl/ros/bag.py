"""An episode as a recording robotics tools open: a ROS 1 bag (``.bag``: ``rosbag play``, RViz) or a
ROS 2 MCAP file (``.mcap``: Foxglove, ``ros2 bag play``), written with ``rosbags`` (no ROS runtime).

Topics (standard message types, the frames ``explorl ros sim`` uses):

| topic | type | rate |
|---|---|---|
| ``/map`` | nav_msgs/OccupancyGrid (the SLAM map, frame ``map``) | every ``map_every_s`` |
| ``/tf`` | tf2_msgs/TFMessage: ``map -> odom`` (the SLAM correction), ``odom -> base_link`` | every frame |
| ``/odom`` | nav_msgs/Odometry (odometry, frame ``odom``) | every frame |
| ``/scan`` | sensor_msgs/LaserScan (the 360° lidar, frame ``base_link``) | every frame |
| ``/explorl/markers`` | visualization_msgs/MarkerArray (frontiers, candidates, goal) | every frame |
| ``/explorl/goal`` | geometry_msgs/PoseStamped (the goal sent, frame ``map``) | when it changes |
| ``/explorl/path`` | nav_msgs/Path (the planned path to it) | when it changes |
| ``/explorl/truth`` | geometry_msgs/PoseStamped (the true pose, frame ``world``) | every frame |

The file is written beside its destination and moved into place when the episode ends, so an
interrupted run leaves no half-written recording.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from explorl.core.errors import ConfigError, ExplorlError
from explorl.core.types import Pose2
from explorl.ros.convert import exploration_markers, grid_to_fields, scan_to_fields, yaw_to_quaternion

FORMATS = {".bag": "ROS 1 bag", ".mcap": "ROS 2 MCAP"}

_DTYPES = {
    "bool": np.bool_, "int8": np.int8, "uint8": np.uint8, "byte": np.uint8, "char": np.uint8,
    "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32, "int64": np.int64,
    "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
}  # fmt: skip
_MARKER_TYPES = {"points": 8, "spheres": 7, "sphere": 2, "line": 4}
"""visualization_msgs/Marker: POINTS, SPHERE_LIST, SPHERE, LINE_STRIP"""


def bag_format(path: str | Path) -> str:
    """'ROS 1 bag' or 'ROS 2 MCAP' by the file's extension; a one-line ConfigError otherwise."""
    kind = FORMATS.get(Path(path).suffix.lower())
    if kind is None:
        raise ConfigError(f"--bag: {path}: the file must end in .bag (ROS 1) or .mcap (ROS 2)")
    return kind


class _Messages:
    """Builds messages of one typestore, filling every field the caller does not give with its zero."""

    def __init__(self, typestore: Any):
        self.ts = typestore

    def __call__(self, typename: str, **given: Any) -> Any:
        cls = self.ts.types[typename]
        _, fields = self.ts.fielddefs[typename]
        args = {}
        for name, desc in fields:
            args[name] = given[name] if name in given else self._zero(desc)
        return cls(**args)

    def _zero(self, desc: tuple[Any, Any]) -> Any:
        kind, rest = desc
        kind = int(kind)
        if kind == 1:  # BASE
            base = rest[0]
            return "" if base == "string" else (False if base == "bool" else _DTYPES[base](0).item())
        if kind == 2:  # NAME
            return self(rest)
        sub, length = rest
        if int(sub[0]) == 1 and sub[1][0] != "string":
            return np.zeros(length if kind == 3 else 0, dtype=_DTYPES[sub[1][0]])
        return [self._zero(sub) for _ in range(length)] if kind == 3 else []

    def time(self, t: float) -> Any:
        sec = math.floor(t)
        return self("builtin_interfaces/msg/Time", sec=int(sec), nanosec=round((t - sec) * 1e9) % 10**9)

    def header(self, t: float, frame: str) -> Any:
        return self("std_msgs/msg/Header", stamp=self.time(t), frame_id=frame)

    def pose(self, x: float, y: float, yaw: float) -> Any:
        qx, qy, qz, qw = yaw_to_quaternion(yaw)
        return self(
            "geometry_msgs/msg/Pose",
            position=self("geometry_msgs/msg/Point", x=float(x), y=float(y), z=0.0),
            orientation=self("geometry_msgs/msg/Quaternion", x=qx, y=qy, z=qz, w=qw),
        )

    def transform(self, t: float, parent: str, child: str, p: Pose2) -> Any:
        qx, qy, qz, qw = yaw_to_quaternion(p.yaw)
        tf = self(
            "geometry_msgs/msg/Transform",
            translation=self("geometry_msgs/msg/Vector3", x=p.x, y=p.y, z=0.0),
            rotation=self("geometry_msgs/msg/Quaternion", x=qx, y=qy, z=qz, w=qw),
        )
        return self(
            "geometry_msgs/msg/TransformStamped",
            header=self.header(t, parent),
            child_frame_id=child,
            transform=tf,
        )


class BagRecorder:
    """Write an episode's frames (:class:`explorl.sim.episode_records.Frame`, from ``run_episode``'s
    ``on_frame``) to ``path``; :meth:`close` finishes the file. ``map_every_s``: the rate of /map."""

    def __init__(self, path: str | Path, map_every_s: float = 1.0):
        try:
            from rosbags.typesys import Stores, get_typestore
        except ImportError:
            raise ExplorlError("--bag needs rosbags: pip install 'explorl[bag]' (or `make setup`)") from None
        self.path = Path(path)
        self.kind = bag_format(self.path)
        self.ros1 = self.kind == "ROS 1 bag"
        self.map_every_s = map_every_s
        self._tmp = Path(
            tempfile.mkdtemp(
                prefix=".explorl-bag-", dir=self.path.parent if self.path.parent.exists() else None
            )
        )
        store = Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_HUMBLE
        self.ts = get_typestore(store)
        if "tf2_msgs/msg/TFMessage" not in self.ts.types:  # rosbags' Noetic store leaves tf2_msgs out
            from rosbags.typesys import get_types_from_msg

            self.ts.register(
                get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
            )
        self.msg = _Messages(self.ts)
        if self.ros1:
            from rosbags.rosbag1 import Writer as Writer1

            self._file = self._tmp / self.path.name
            self.writer: Any = Writer1(self._file)
        else:
            from rosbags.rosbag2 import StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2

            self._file = self._tmp / "episode" / "episode.mcap"
            self.writer = Writer2(self._tmp / "episode", version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self._conns: dict[str, Any] = {}
        self._next_map_t = -math.inf
        self._last_goal: tuple[float, float] | None = None
        self.messages = 0

    def _write(self, topic: str, typename: str, t: float, message: Any) -> None:
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._conns[topic] = self.writer.add_connection(topic, typename, typestore=self.ts)
        data = (
            self.ts.serialize_ros1(message, typename)
            if self.ros1
            else self.ts.serialize_cdr(message, typename)
        )
        self.writer.write(conn, round(t * 1e9), data)
        self.messages += 1

    def on_frame(self, f: Any) -> None:
        m, t = self.msg, float(f.t)
        if t >= self._next_map_t:
            self._next_map_t = t + self.map_every_s
            g = grid_to_fields(f.grid)
            info = m(
                "nav_msgs/msg/MapMetaData",
                map_load_time=m.time(t),
                resolution=float(g.resolution),
                width=int(g.width),
                height=int(g.height),
                origin=m.pose(g.origin.x, g.origin.y, g.origin.yaw),
            )
            grid = m(
                "nav_msgs/msg/OccupancyGrid",
                header=m.header(t, "map"),
                info=info,
                data=g.data.astype(np.int8),
            )
            self._write("/map", "nav_msgs/msg/OccupancyGrid", t, grid)
        odom = f.odom if f.odom is not None else f.pose
        correction = f.pose.compose(odom.inverse())  # map -> odom, so that map -> base_link is the estimate
        tfs = [m.transform(t, "map", "odom", correction), m.transform(t, "odom", "base_link", odom)]
        self._write("/tf", "tf2_msgs/msg/TFMessage", t, m("tf2_msgs/msg/TFMessage", transforms=tfs))
        v, w = f.velocity
        twist = m(
            "geometry_msgs/msg/Twist",
            linear=m("geometry_msgs/msg/Vector3", x=float(v), y=0.0, z=0.0),
            angular=m("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=float(w)),
        )
        od = m(
            "nav_msgs/msg/Odometry",
            header=m.header(t, "odom"),
            child_frame_id="base_link",
            pose=m("geometry_msgs/msg/PoseWithCovariance", pose=m.pose(odom.x, odom.y, odom.yaw)),
            twist=m("geometry_msgs/msg/TwistWithCovariance", twist=twist),
        )
        self._write("/odom", "nav_msgs/msg/Odometry", t, od)
        if f.scan is not None:
            s = scan_to_fields(f.scan)
            scan = m(
                "sensor_msgs/msg/LaserScan",
                header=m.header(t, "base_link"),
                angle_min=s.angle_min,
                angle_max=s.angle_max,
                angle_increment=s.angle_increment,
                range_min=s.range_min,
                range_max=s.range_max,
                ranges=s.ranges.astype(np.float32),
            )
            self._write("/scan", "sensor_msgs/msg/LaserScan", t, scan)
        truth = m(
            "geometry_msgs/msg/PoseStamped", header=m.header(t, "world"), pose=m.pose(*f.true_pose.as_array())
        )
        self._write("/explorl/truth", "geometry_msgs/msg/PoseStamped", t, truth)
        self._write("/explorl/markers", "visualization_msgs/msg/MarkerArray", t, self._markers(f, t))
        goal = None if f.goal is None else (float(f.goal[0]), float(f.goal[1]))
        if goal is not None and goal != self._last_goal:
            ps = m(
                "geometry_msgs/msg/PoseStamped", header=m.header(t, "map"), pose=m.pose(goal[0], goal[1], 0.0)
            )
            self._write("/explorl/goal", "geometry_msgs/msg/PoseStamped", t, ps)
            if f.path is not None and len(f.path):
                poses = [
                    m("geometry_msgs/msg/PoseStamped", header=m.header(t, "map"), pose=m.pose(x, y, 0.0))
                    for x, y in np.asarray(f.path)[:, :2].tolist()
                ]
                self._write(
                    "/explorl/path",
                    "nav_msgs/msg/Path",
                    t,
                    m("nav_msgs/msg/Path", header=m.header(t, "map"), poses=poses),
                )
        self._last_goal = goal

    def _markers(self, f: Any, t: float) -> Any:
        m = self.msg
        centroids = np.array([c.centroid for c in f.candidates]).reshape(-1, 2)
        out = [m("visualization_msgs/msg/Marker", header=m.header(t, "map"), action=3)]  # DELETEALL
        for spec in exploration_markers(f.frontier_xy, centroids, f.goal):
            if len(spec.points) == 0:
                continue
            r, g, b, a = spec.color
            kw: dict[str, Any] = {}
            if spec.kind == "sphere":
                kw["pose"] = m.pose(float(spec.points[0, 0]), float(spec.points[0, 1]), 0.0)
            else:
                kw["pose"] = m.pose(0.0, 0.0, 0.0)
                kw["points"] = [
                    m("geometry_msgs/msg/Point", x=float(x), y=float(y), z=0.0) for x, y in spec.points
                ]
            out.append(
                m(
                    "visualization_msgs/msg/Marker",
                    header=m.header(t, "map"),
                    ns=spec.ns,
                    id=spec.id,
                    type=_MARKER_TYPES[spec.kind],
                    action=0,
                    scale=m("geometry_msgs/msg/Vector3", x=spec.scale, y=spec.scale, z=spec.scale),
                    color=m("std_msgs/msg/ColorRGBA", r=r, g=g, b=b, a=a),
                    **kw,
                )
            )
        return m("visualization_msgs/msg/MarkerArray", markers=out)

    def close(self) -> Path:
        """Finish the file and move it to ``path`` (atomically); returns ``path``."""
        self.writer.close()
        os.replace(self._file, self.path)
        shutil.rmtree(self._tmp, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        """Drop the unfinished recording (nothing is left at ``path``)."""
        try:
            self.writer.close()
        except Exception:
            pass
        shutil.rmtree(self._tmp, ignore_errors=True)
