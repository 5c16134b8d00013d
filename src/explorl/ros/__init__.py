"""The ROS 1 bridge: ``explorl ros explore`` (frontier exploration node) and ``explorl ros sim``
(explorl's simulator as a ROS robot). rospy is imported only inside the nodes (:mod:`explorl.ros.env`
finds Debian's ROS packages); :mod:`explorl.ros.convert` and :mod:`explorl.ros.explorer` need no ROS."""
