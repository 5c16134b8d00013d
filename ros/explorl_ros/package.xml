<?xml version="1.0"?>
<package format="2">
  <name>explorl_ros</name>
  <version>0.1.0</version>
  <description>Launch files for explorl's ROS 1 nodes (explorl ros explore, explorl ros sim). The nodes
    themselves are the `explorl` command; put this folder on ROS_PACKAGE_PATH.</description>
  <maintainer email="explorl@example.org">explorl developers</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>actionlib</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>move_base_msgs</exec_depend>
</package>
