"""ROS 2 adapters: the ``rig`` node, ``replay`` and the shutdown handling they share."""
