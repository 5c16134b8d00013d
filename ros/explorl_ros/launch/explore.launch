<launch>
  <!-- explorl's exploration node on a real robot or in Gazebo, next to a running SLAM (publishing
       /map and the map -> base_footprint tf) and move_base. Remap to your robot's names:
       roslaunch explorl_ros explore.launch map_topic:=/rtabmap/grid_map robot_frame:=base_link -->
  <arg name="selector" default="nearest"/>
  <arg name="map_topic" default="/map"/>
  <arg name="global_frame" default="map"/>
  <arg name="robot_frame" default="base_footprint"/>
  <arg name="move_base" default="move_base"/>
  <arg name="goal_timeout_s" default="180.0"/>
  <node pkg="explorl_ros" type="explore" name="explorl_explore" output="screen">
    <param name="selector" value="$(arg selector)"/>
    <param name="map_topic" value="$(arg map_topic)"/>
    <param name="global_frame" value="$(arg global_frame)"/>
    <param name="robot_frame" value="$(arg robot_frame)"/>
    <param name="move_base" value="$(arg move_base)"/>
    <param name="goal_timeout_s" value="$(arg goal_timeout_s)"/>
  </node>
</launch>
