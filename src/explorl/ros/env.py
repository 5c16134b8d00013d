"""Finding ROS 1: Debian installs rospy and the messages into ``/usr/lib/python3/dist-packages``, which
a venv does not see; it is appended (not prepended: the venv's numpy and friends win) to ``sys.path``."""

from __future__ import annotations

import os
import sys

DIST_PACKAGES = "/usr/lib/python3/dist-packages"


def add_ros_path() -> None:
    extra = os.environ.get("EXPLORL_ROS_PYTHONPATH", DIST_PACKAGES)
    for p in extra.split(os.pathsep):
        if p and p not in sys.path and os.path.isdir(p):
            sys.path.append(p)


def ros_import_error() -> str | None:
    """None when rospy, actionlib, tf2_ros and every message package explorl uses import."""
    add_ros_path()
    try:
        import actionlib  # noqa: F401
        import rospy  # noqa: F401
        import tf2_ros  # noqa: F401
        from move_base_msgs.msg import MoveBaseAction  # noqa: F401
        from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: F401
        from rosgraph_msgs.msg import Clock  # noqa: F401
        from sensor_msgs.msg import LaserScan  # noqa: F401
        from visualization_msgs.msg import MarkerArray  # noqa: F401
    except ImportError as exc:
        return f"{exc.__class__.__name__}: {exc}"
    return None


INSTALL_HINT = (
    "on Debian: apt-get install python3-rospy python3-actionlib python3-tf2-ros python3-nav-msgs "
    "python3-sensor-msgs python3-visualization-msgs ros-move-base-msgs (`.ci/run` installs them all; "
    "see docs/ros.md)"
)
"""what to install for the ROS 1 bridge (the CLI's error and the tests' skip reason)"""


def require_ros() -> None:
    reason = ros_import_error()
    if reason is not None:
        from explorl.core.errors import ExplorlError

        raise ExplorlError(f"ROS 1 is not usable ({reason}); {INSTALL_HINT}")


def require_master() -> None:
    """A one-line error when no ROS master answers at ``ROS_MASTER_URI`` (rospy would raise a raw
    socket error from deep inside ``init_node``)."""
    import xmlrpc.client

    from explorl.core.errors import ExplorlError

    uri = os.environ.get("ROS_MASTER_URI", "http://localhost:11311/")
    try:
        import socket

        old = socket.getdefaulttimeout()
        socket.setdefaulttimeout(3.0)
        try:
            xmlrpc.client.ServerProxy(uri).getPid("/explorl")
        finally:
            socket.setdefaulttimeout(old)
    except (OSError, xmlrpc.client.Error) as exc:
        raise ExplorlError(
            f"ROS_MASTER_URI={uri}: no ROS master answers ({exc}); start roscore first"
        ) from None


def init_node(name: str, argv: list[str]) -> None:
    """``rospy.init_node`` with SIGINT/SIGTERM shutting the node down from a thread of its own.

    rospy's own handler runs its shutdown (which unregisters from the master over XML-RPC) inside the
    signal handler, that is in the main thread between two bytecodes. When the signal lands while the
    main thread is itself inside an XML-RPC call (every ``rospy.logerr`` asks the master for a cached
    parameter), the handler waits for the proxy's lock the main thread holds: the node never exits.
    Here the handler only starts a thread that runs the same shutdown; the main thread carries on,
    releases the lock, and sees ``rospy.is_shutdown()`` at its next check. A second signal while that
    shutdown is still under way (a master that no longer answers) ends the process at once, with exit
    code 128 + the signal's number."""
    import signal
    import threading

    import rospy

    rospy.init_node(name, argv=argv, disable_signals=True)
    shutdown: list[threading.Thread] = []

    def on_signal(sig: int, _frame: object) -> None:
        if shutdown and shutdown[0].is_alive():
            sys.stderr.write(f"{name}: signal {sig} during the shutdown; exiting now\n")
            sys.stderr.flush()
            os._exit(128 + sig)
        if not shutdown:
            t = threading.Thread(target=rospy.signal_shutdown, args=(f"signal-{sig}",), name="shutdown")
            shutdown.append(t)
            t.start()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
