<?xml version="1.0"?>
<!--
  A small robot description of the rig for robot_state_publisher and ros2_control_node: the drive
  and mass m as two prismatic joints along x (positions in m, the rig's units: si), and the
  ros2_control tag of stickslip_rig.ros2_control.xacro.
    xacro stickslip_rig.urdf.xacro > stickslip_rig.urdf
-->
<robot name="stickslip_rig" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="rig" default="/rig"/>
  <xacro:include filename="$(find stickslip_ros)/config/stickslip_rig.ros2_control.xacro"/>

  <link name="world"/>
  <link name="drive_link">
    <inertial><mass value="1.0"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
  </link>
  <link name="slider_link">
    <inertial><mass value="1.0"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
  </link>

  <joint name="drive" type="prismatic">
    <parent link="world"/>
    <child link="drive_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000.0" upper="1000.0" velocity="10.0" effort="1e6"/>
  </joint>
  <joint name="slider" type="prismatic">
    <parent link="world"/>
    <child link="slider_link"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000.0" upper="1000.0" velocity="10.0" effort="1e6"/>
  </joint>

  <xacro:stickslip_rig_ros2_control rig="$(arg rig)"/>
</robot>
