<launch>
  <!-- explorl's simulator as the robot and explorl's exploration node, without Gazebo or move_base.
       roslaunch explorl_ros explore_sim.launch world:=aws_house selector:=explore_lite -->
  <arg name="world" default="aws_house"/>
  <arg name="selector" default="nearest"/>
  <arg name="perfect_slam" default="false"/>
  <arg name="rate" default="1.0"/>
  <arg name="summary" default=""/>
  <param name="/use_sim_time" value="true"/>
  <node pkg="explorl_ros" type="sim" name="explorl_sim" output="screen" required="true">
    <param name="world" value="$(arg world)"/>
    <param name="perfect_slam" value="$(arg perfect_slam)"/>
    <param name="rate" value="$(arg rate)"/>
  </node>
  <node pkg="explorl_ros" type="explore" name="explorl_explore" output="screen">
    <param name="selector" value="$(arg selector)"/>
    <param name="summary" value="$(arg summary)"/>
  </node>
</launch>
