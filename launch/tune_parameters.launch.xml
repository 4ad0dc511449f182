<?xml version="1.0"?>
<launch>
  <!-- tune_parameters.yaml: what `rlses run config/tune_parameters.yaml` starts against your own running system (rlses_run: plant: none; real time). Start your system first (the example: examples/mass_spring_pid.py). -->
  <arg name="record" default="true" description="start mcap_recorder (true/false)"/>
  <arg name="output" default="tune_parameters.mcap" description="MCAP file the recorder writes"/>
  <arg name="duration" default="40.0" description="s of the run from the first y (0: until stopped)"/>
  <let name="y_from_topic_start_gate" value="y:2" if="$(var record)"/>
  <let name="y_from_topic_start_gate" value="y:1" unless="$(var record)"/>
  <let name="estimator_start_gate" value="gradient:2" if="$(var record)"/>
  <let name="estimator_start_gate" value="gradient:1" unless="$(var record)"/>
  <let name="controller_start_gate" value="theta_hat:2" if="$(var record)"/>
  <let name="controller_start_gate" value="theta_hat:1" unless="$(var record)"/>
  <let name="controller_wait_for_subscribers" value="3" if="$(var record)"/>
  <let name="controller_wait_for_subscribers" value="2" unless="$(var record)"/>
  <group if="$(var record)">
    <node pkg="rlses_ros" exec="mcap_recorder" name="recorder" output="screen">
      <param from="$(find-pkg-share rlses_ros)/config/tune_parameters.yaml"/>
      <param name="mode" value="realtime"/>
      <param name="node_names" value="y_from_topic,theta_to_params,estimator,controller" value-sep=","/>
      <param name="output" value="$(var output)"/>
      <param name="scenario_file" value="$(find-pkg-share rlses_ros)/config/tune_parameters.yaml"/>
      <param name="seed" value="0"/>
      <param name="topics" value="y,theta,theta_hat,gradient,/diagnostics,theta_applied,/tracking_error" value-sep=","/>
      <param name="use_sim_time" value="false"/>
    </node>
  </group>
  <node pkg="rlses_ros" exec="y_from_topic" name="y_from_topic" output="screen">
    <param from="$(find-pkg-share rlses_ros)/config/tune_parameters.yaml"/>
    <param name="duration" value="$(var duration)"/>
    <param name="field" value="data"/>
    <param name="mode" value="realtime"/>
    <param name="rate" value="50.0"/>
    <param name="sign" value="-1"/>
    <param name="start_gate" value="$(var y_from_topic_start_gate)" value-sep=","/>
    <param name="theta0" value="[3.0]"/>
    <param name="topic" value="/tracking_error"/>
    <param name="type" value="std_msgs/msg/Float64"/>
    <param name="use_sim_time" value="false"/>
  </node>
  <node pkg="rlses_ros" exec="theta_to_params" name="theta_to_params" output="screen">
    <param from="$(find-pkg-share rlses_ros)/config/tune_parameters.yaml"/>
    <param name="mode" value="realtime"/>
    <param name="parameter_names" value="kd" value-sep=","/>
    <param name="rate" value="50.0"/>
    <param name="target_node" value="/mass_spring_pid"/>
    <param name="theta0" value="[3.0]"/>
    <param name="use_sim_time" value="false"/>
    <param name="value_min" value="[0.5]"/>
  </node>
  <node pkg="rlses_ros" exec="rls_estimator" name="estimator" output="screen">
    <param from="$(find-pkg-share rlses_ros)/config/tune_parameters.yaml"/>
    <param name="distance_forgetting" value="0.3"/>
    <param name="dither_amplitude" value="[1.0]"/>
    <param name="dither_frequency" value="[2.0]"/>
    <param name="forgetting" value="0.5"/>
    <param name="initial_covariance" value="1000000.0"/>
    <param name="mode" value="realtime"/>
    <param name="model" value="quadratic"/>
    <param name="output" value="newton"/>
    <param name="rate" value="50.0"/>
    <param name="start_gate" value="$(var estimator_start_gate)" value-sep=","/>
    <param name="theta0" value="[3.0]"/>
    <param name="use_sim_time" value="false"/>
  </node>
  <node pkg="rlses_ros" exec="es_controller" name="controller" output="screen">
    <param from="$(find-pkg-share rlses_ros)/config/tune_parameters.yaml"/>
    <param name="dither_amplitude" value="[1.0]"/>
    <param name="dither_frequency" value="[2.0]"/>
    <param name="gain" value="0.5"/>
    <param name="mode" value="realtime"/>
    <param name="rate" value="50.0"/>
    <param name="start_gate" value="$(var controller_start_gate)" value-sep=","/>
    <param name="theta0" value="[3.0]"/>
    <param name="theta_max" value="[60.0]"/>
    <param name="theta_min" value="[0.5]"/>
    <param name="use_sim_time" value="false"/>
    <param name="wait_for_subscribers" value="$(var controller_wait_for_subscribers)"/>
  </node>
</launch>
