# Controllers of the rig as ros2_control hardware (docs/ros2_control.md):
#   ros2 run controller_manager ros2_control_node --ros-args --params-file stickslip_rig_controllers.yaml
#   ros2 run controller_manager spawner joint_state_broadcaster drive_velocity_controller
controller_manager:
  ros__parameters:
    update_rate: 100   # [Hz] read/update/write cycles: one command to the rig a cycle

    # /joint_states: every state interface of the rig's two joints, as read from the rig
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster

    drive_velocity_controller:
      type: velocity_controllers/JointGroupVelocityController

# std_msgs/Float64MultiArray on /drive_velocity_controller/commands: data = [drive velocity, m/s]
drive_velocity_controller:
  ros__parameters:
    joints: [drive]
