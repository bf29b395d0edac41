<?xml version="1.0"?>
<!--
  The simulated arm under DOB control: simulator + controller, and with record:=true the MCAP
  recorder. ros2 launch dob_tools sim_control.launch.xml [name:=value ...]
  Values are typed as YAML by launch_ros: write doubles with a decimal point (payload:=5.0).
-->
<launch>
  <arg name="params_file" default="$(find-pkg-share dob_controller)/config/paper_dob.yaml"
       description="controller parameter file (joints, gains, Q-filter profiles)"/>
  <arg name="arm_config" default="$(find-pkg-share flexible_arm_sim)/config/paper_arm.yaml"
       description="simulator arm YAML; its joint names must be the controller's joints"/>
  <arg name="timing_mode" default="lockstep"
       description="lockstep: one simulated period per controller answer; realtime: wall clock"/>
  <arg name="payload" default="-1.0"
       description="tip payload [kg]; -1.0: the value of arm_config"/>
  <arg name="record" default="false" description="true: also run the MCAP recorder"/>
  <arg name="bag" default="bags/rosbag2_{stamp}"
       description="recorder output directory; {stamp}: its start time"/>
  <arg name="use_sim_time" default="false"
       description="ROS time of the controller and the recorder from the simulator's /clock"/>

  <node pkg="flexible_arm_sim" exec="sim_node" name="flexible_arm_sim" output="screen">
    <param name="arm_config" value="$(var arm_config)"/>
    <param name="timing_mode" value="$(var timing_mode)"/>
    <param name="payload" value="$(var payload)"/>
  </node>

  <node pkg="dob_controller" exec="controller_node" name="dob_controller" output="screen">
    <param from="$(var params_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>

  <node pkg="dob_tools" exec="recorder_node" name="dob_recorder" output="screen"
        if="$(var record)">
    <param name="output" value="$(var bag)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
