"""
The rig as ros2_control hardware: the JointState commands and states of a topic interface.

``ros-controls/topic_based_hardware_interfaces``' ``JointStateTopicSystem`` is the other side:
it publishes a command as ``sensor_msgs/JointState`` whose ``name[]`` lists every joint of its
``ros2_control`` tag and whose ``velocity[]`` holds one value per joint with a velocity command
interface, in the order of ``name[]``; it reads states as ``sensor_msgs/JointState`` matched by
joint name, ``position[i]`` for every name, velocity and effort when given, non-finite values
skipped.  The rig has two joints (``config/stickslip_rig.ros2_control.xacro``):

* the drive (default name ``drive``): velocity command interface (the drive setpoint, ramped at
  |a| as ``~/drive_setpoint``); states position y, velocity, effort = the drive spring's force
  (K (y - x1) on M, :func:`drive_force`);
* the slider (default ``slider``, mass m): states only, position x2, its velocity, effort = the
  contact force.

Needs the ROS message packages, not rclpy.  Values are in the node's units.
"""

from dataclasses import dataclass
import math
from typing import Mapping, Optional, Union

from sensor_msgs.msg import JointState

from stickslip_ros.core import Parameters, Setpoint, Snapshot

# JointState position/effort arrays of a command: the drive takes a velocity command only.
_NOT_COMMANDED = ('position', 'effort')


@dataclass(frozen=True)
class Joints:
    """The joint names of the rig's ros2_control tag (hw_drive_joint, hw_slider_joint)."""

    drive: str = 'drive'
    slider: str = 'slider'

    def refusal(self) -> Optional[str]:
        """Return why these names cannot be used, or None."""
        for role, name in (('drive', self.drive), ('slider', self.slider)):
            if not isinstance(name, str) or not name.strip():
                return f'the {role} joint needs a name, got {name!r}'
        if self.drive == self.slider:
            return f'the drive and slider joints need two names, both are {self.drive!r}'
        return None


def drive_force(snapshot: Snapshot, params: Parameters) -> float:
    """Return the drive spring's force, dimensionless: K (y - x1) on M, or k (y - x2) one-mass."""
    if params.model == 'two_mass':
        return params.sigma * (snapshot.eta - snapshot.xi1)
    return snapshot.xi1 - snapshot.xi2   # one-mass (Fig. 12): xi1 is the drive


def command_setpoint(msg: JointState, units, joints: Joints) -> Union[Setpoint, str]:
    """
    Return the drive setpoint a JointState command asks for, or the one-line reason it is refused.

    ``name[]`` may list only the rig's joints, each once, and must list the drive;
    ``velocity[]`` has one value per named joint with a velocity command interface (the drive
    alone), ``position[]`` and ``effort[]`` none; the value is finite, in velocity units.
    """
    names = list(msg.name)
    known = (joints.drive, joints.slider)
    unknown = [n for n in names if n not in known]
    if unknown:
        return (f'joint command names unknown joint(s) {", ".join(map(repr, unknown))}; the '
                f'rig has {joints.drive!r} (velocity command) and {joints.slider!r} (states '
                'only)')
    if len(set(names)) != len(names):
        return f'joint command names a joint twice: name = {names!r}'
    if joints.drive not in names:
        return f'joint command has no {joints.drive!r} joint: name = {names!r}'
    for field in _NOT_COMMANDED:
        values = getattr(msg, field)
        if len(values):
            return (f'joint command has {len(values)} {field} value(s): {joints.drive!r} takes a '
                    'velocity command only, and the slider none')
    if len(msg.velocity) != 1:
        return (f'joint command has {len(msg.velocity)} velocity value(s) for name = '
                f'{names!r}: one is expected, for {joints.drive!r}, the one joint with a '
                'velocity command interface')
    raw = msg.velocity[0]
    if not math.isfinite(raw):
        return f'joint command velocity of {joints.drive!r} is not finite: {raw!r}'
    velocity = units.to_velocity(raw)
    if not math.isfinite(velocity):
        return (f'joint command velocity {raw!r} {units.label("velocity")} of {joints.drive!r} is '
                f'out of range ({velocity!r} dimensionless)')
    return Setpoint(velocity=velocity)


def joint_states(snapshot: Snapshot, params: Parameters, units, joints: Joints, stamp,
                 measured: Optional[Mapping[str, Optional[float]]] = None) -> JointState:
    """
    Return the state message of the two joints at ``snapshot`` (stamp: a builtin Time).

    ``measured``: the instruments' values by quantity (:mod:`stickslip_ros.rig.instruments`);
    where given they replace the slider's position, velocity and effort and the drive's effort
    (None, no measurement this tick, becomes NaN, which the hardware interface skips).  The
    drive's position and velocity are the drive's own, as its motor controller reports them.
    """
    exact = {'x2': units.position(snapshot.xi2), 'x2_dot': units.velocity(snapshot.xi2_dot),
             'contact_force': units.force(snapshot.contact_force),
             'drive_force': units.force(drive_force(snapshot, params))}
    if measured is not None:
        exact = {k: (math.nan if measured.get(k, v) is None else measured.get(k, v))
                 for k, v in exact.items()}
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = 'rig'
    msg.name = [joints.drive, joints.slider]
    msg.position = [units.position(snapshot.eta), exact['x2']]
    msg.velocity = [units.velocity(snapshot.eta_dot), exact['x2_dot']]
    msg.effort = [exact['drive_force'], exact['contact_force']]
    return msg
