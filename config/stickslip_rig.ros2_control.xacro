<?xml version="1.0"?>
<!--
  The stickslip_ros rig as ros2_control hardware, through ros-controls/topic_based_hardware_interfaces'
  JointStateTopicSystem: it publishes the commands on /rig/hw/joint_commands (sensor_msgs/JointState,
  reliable, depth 1) and reads the rig's states from /rig/hw/joint_states (sensor-data QoS), by joint name.

  Joints (the rig's parameters hw_drive_joint and hw_slider_joint name them):
    drive   velocity command (the drive setpoint, ramped at |a|); states position y, velocity,
            effort = the drive spring's force K (y - x1)
    slider  states only: position x2, its velocity, effort = the contact force

  trigger_joint_command_threshold = -1: JointStateTopicSystem::write() publishes only when the sum
  over joints of |position state - position command| exceeds the threshold (default 1e-5).  A
  velocity-only system never sets a position command (it stays 0), so with the default the rig
  would get no command while the drive rests near position 0, and a command sent then is lost;
  -1 makes write() publish every cycle.  The rig applies each one (the same value again changes
  nothing in the motion) and reports it on /rig/events.
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="stickslip_rig_ros2_control" params="name:=stickslip_rig rig:=/rig
      drive:=drive slider:=slider">
    <ros2_control name="${name}" type="system">
      <hardware>
        <plugin>joint_state_topic_hardware_interface/JointStateTopicSystem</plugin>
        <param name="joint_commands_topic">${rig}/hw/joint_commands</param>
        <param name="joint_states_topic">${rig}/hw/joint_states</param>
        <param name="trigger_joint_command_threshold">-1</param>
        <param name="sum_wrapped_joint_states">false</param>
      </hardware>
      <joint name="${drive}">
        <command_interface name="velocity"/>
        <state_interface name="position"/>
        <state_interface name="velocity"/>
        <state_interface name="effort"/>
      </joint>
      <joint name="${slider}">
        <state_interface name="position"/>
        <state_interface name="velocity"/>
        <state_interface name="effort"/>
      </joint>
    </ros2_control>
  </xacro:macro>
</robot>
