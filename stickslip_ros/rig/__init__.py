"""
The rig as a device, without ROS: its controller, tick pacing, units and message set.

The ROS node (``stickslip_ros.ros.rig_node``) and re-simulation are adapters over this layer.
"""
