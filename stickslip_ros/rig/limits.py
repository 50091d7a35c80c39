"""
The drive's actuator limits: a velocity limit and an acceleration limit (dimensionless).

``drive_velocity_limit`` (0: none) bounds the drive velocity: a setpoint from a topic
(``~/drive_setpoint``, ros2_control's ``~/hw/joint_commands``) beyond it is limited to it, and
the ``disturbance`` event of that setpoint carries ``requested``, the velocity asked for.  The
parameters that set a velocity directly (``setpoint``, ``v``) are refused beyond it, as is a
limit below them, so that what the parameters show is what the drive does.

``drive_acceleration_limit`` (0: none) bounds the drive's acceleration.  The drive ramps to a
new setpoint at exactly |a| (eq. 7): a limit below |a| would change the paper's drive, so an
``a`` beyond the limit is refused with the reason, as is a limit below |a| in force.

A change of either is a ``drive_limits`` event at the tick that applies it (re-simulation
applies it there again).  No ROS in here.
"""

import math
from typing import Callable, Optional

VELOCITY_LIMIT = 'drive_velocity_limit'
ACCELERATION_LIMIT = 'drive_acceleration_limit'


def limited(velocity: float, limit: float) -> float:
    """Return ``velocity`` limited to [-limit, limit] (``limit`` 0: unlimited)."""
    if limit > 0.0 and abs(velocity) > limit:
        return math.copysign(limit, velocity)
    return velocity


def reason(settings: dict, params, value_of: Callable) -> Optional[str]:
    """
    Return why a request cannot be put in force under the drive limits, or None.

    ``settings``: the node's own parameters of the request; ``params``: the model parameters
    it puts in force; ``value_of(name)``: a parameter's value in force.
    """
    v_limit = settings.get(VELOCITY_LIMIT, value_of(VELOCITY_LIMIT))
    a_limit = settings.get(ACCELERATION_LIMIT, value_of(ACCELERATION_LIMIT))
    if v_limit > 0.0:
        for name in ('setpoint', 'v'):
            value = getattr(params, name)
            if abs(value) > v_limit:
                return (f'{name} = {value!r} is beyond {VELOCITY_LIMIT} = {v_limit!r} '
                        f'(|{name}| <= the limit; lower {name} first to lower the limit)')
    if a_limit > 0.0 and abs(params.a) > a_limit:
        return (f'a = {params.a!r} is beyond {ACCELERATION_LIMIT} = {a_limit!r}: the drive '
                'ramps at exactly |a| (eq. 7), so |a| must be within the limit (lower |a| '
                'first to lower the limit)')
    return None
