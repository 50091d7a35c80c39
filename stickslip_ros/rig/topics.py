"""
What the rig publishes, shared by the live node, batch sessions and re-simulation.

ROS-free: names and field maps only, so that a batch session written without a ROS graph
carries exactly the live node's topics.
"""

import math

NAMESPACE = '/rig'
# (Float64 topic under the node, Snapshot/Samples field, unit kind)
FLOAT_TOPICS = (
    ('xi1', 'xi1', 'position'),
    ('xi2', 'xi2', 'position'),
    ('xi1_dot', 'xi1_dot', 'velocity'),
    ('xi2_dot', 'xi2_dot', 'velocity'),
    ('contact_force', 'contact_force', 'force'),
    ('drive', 'eta', 'position'),
    ('drive_velocity', 'eta_dot', 'velocity'),
)
# sensor_msgs/JointState names of mass M (x1) and mass m (x2)
JOINT_NAMES = ('x1', 'x2')


def json_safe(value):
    """Make a value JSON-serialisable without NaN/inf (they become null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    try:
        return json_safe(float(value))
    except (TypeError, ValueError):
        return str(value)
