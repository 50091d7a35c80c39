"""
The rig's messages: every topic in one table, and the message set of a tick.

The live node, the batch session writer and any other front end (Foxglove) build what they
publish or write here, from a :class:`stickslip_ros.core.Snapshot` and the rig's events, so
"a batch session has the live node's format" holds by construction.  Needs the ROS message
packages (std_msgs, geometry_msgs, ...), not rclpy.

Topic names are relative to the node (``~/xi1`` is ``/rig/xi1`` for the node ``/rig``) unless
they start with ``/``.  Values are in the node's units (:class:`stickslip_ros.rig.units.Units`);
stamps are the simulation time t = tau / omega0.
"""

from dataclasses import dataclass
import json
import math
from typing import Callable, NamedTuple, Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, String

from stickslip_ros.core import (Displacement, Impulse, MODE_NAMES, Parameters,
                                PhysicalParameters, Scales, Setpoint, Snapshot, Stop)
from stickslip_ros.rig.events import events_text, json_safe
from stickslip_ros.rig.hardware import command_setpoint, drive_force, joint_states, Joints
from stickslip_ros.rig.measurement import exact_values
from stickslip_ros.rig.units import Units

NAMESPACE = '/rig'
# The scales of config/rig.yaml: a 1 kg, 10 kN/m, 10 N lab rig (omega0 = 100 rad/s, X0 = 1 mm).
DEFAULT_SCALES = Scales(m=1.0, k=1e4, R_S=10.0)
# sensor_msgs/JointState names of mass M (x1) and mass m (x2)
JOINT_NAMES = ('x1', 'x2')

# QoS classes of the topics:
STATE = 'state'              # every tick: best effort, as sensor drivers publish streams
EVENTS = 'events'            # rare and each one matters: reliable, deep history
DIAGNOSTICS = 'diagnostics'  # 1 Hz: reliable
INPUT = 'input'              # commands: reliable, sized for bursts
SENSOR_DATA = 'sensor_data'  # every tick, ros2_control's side: rclcpp::SensorDataQoS()


@dataclass(frozen=True)
class Qos:
    """
    The QoS a topic class is offered with (what the node's endpoints use, sessions record).

    State streams are best effort, as sensor drivers publish them: a dead or slow subscriber
    costs the tick nothing (a reliable subscriber does not match them; ``ros2 topic echo``,
    rosbag2 and Foxglove adapt to the publisher).  Events and diagnostics are reliable; inputs
    are reliable with a deep history, so that a burst is queued rather than overwritten.
    """

    reliability: str
    depth: int
    durability: str = 'volatile'


QOS = {STATE: Qos('best_effort', 10), EVENTS: Qos('reliable', 10000),
       DIAGNOSTICS: Qos('reliable', 10), INPUT: Qos('reliable', 10000),
       SENSOR_DATA: Qos('best_effort', 5)}


# eq=False: a topic is one of the constants below, hashed by identity (it keys the tick's
# per-message lookups).
@dataclass(frozen=True, eq=False)
class Topic:
    """One topic of the rig: its name, type, QoS class and what it carries."""

    name: str
    type: type   # noqa: A003 - the message type, as rclpy names it
    qos: str
    description: str
    field: Optional[str] = None       # Snapshot field of a Float64 state topic
    unit: Optional[str] = None        # 'position' | 'velocity' | 'force'

    def resolve(self, node: str = NAMESPACE) -> str:
        """Return the full name under the node ``node`` (e.g. '/rig')."""
        if self.name.startswith('/'):
            return self.name
        return node.rstrip('/') + '/' + self.name[2:]


def _float_topic(name, field, unit, description):
    return Topic('~/' + name, Float64, STATE, description, field, unit)


# Published every tick, in this order.
FLOAT_TOPICS = (
    _float_topic('xi1', 'xi1', 'position', 'position of mass M, x1 (xi1 X0)'),
    _float_topic('xi2', 'xi2', 'position', 'position of mass m, x2 (xi2 X0)'),
    _float_topic('xi1_dot', 'xi1_dot', 'velocity', "velocity of mass M (xi1' X0 omega0)"),
    _float_topic('xi2_dot', 'xi2_dot', 'velocity', "velocity of mass m (xi2' X0 omega0)"),
    _float_topic('contact_force', 'contact_force', 'force', 'contact force F R_S, eq. (10)'),
    _float_topic('drive', 'eta', 'position', 'drive position y (eta X0), eq. (7)'),
    _float_topic('drive_velocity', 'eta_dot', 'velocity', "drive velocity (eta' X0 omega0)"),
)
JOINT_STATES = Topic('~/joint_states', JointState, STATE,
                     "joints 'x1' (M) and 'x2' (m): position, velocity; effort: the drive "
                     "spring's force on M and the contact force on m")
CONTACT_WRENCH = Topic('~/contact_wrench', WrenchStamped, STATE,
                       "the contact force on m as force.x, frame 'contact'")
PHASE = Topic('~/phase', String, STATE, "'slip_forward', 'stick' or 'slip_backward'")
EVENTS_TOPIC = Topic('~/events', String, EVENTS,
                     "a tick's events, one JSON object per line (stickslip_ros.rig.events)")
CLOCK = Topic('/clock', Clock, STATE, 'simulation time (parameter publish_clock)')
DIAGNOSTICS_TOPIC = Topic('/diagnostics', DiagnosticArray, DIAGNOSTICS,
                          'tick health, counts, recorder state, at 1 Hz')
# The instruments' readings (stickslip_ros.rig.instruments), one per measured quantity: the
# exact values while the instrument is off, no message while it has none (latency, dropout).
MEASURED_TOPICS = {
    q: Topic('~/measured/' + q, Float64, STATE, f'{description}, as its instrument measures it',
             unit=unit)
    for q, unit, description in (
        ('x1', 'position', 'position of mass M'), ('x2', 'position', 'position of mass m'),
        ('x1_dot', 'velocity', 'velocity of mass M'), ('x2_dot', 'velocity', 'velocity of mass m'),
        ('contact_force', 'force', 'contact force'),
        ('drive_force', 'force', "the drive spring's force on M"))}
HW_STATES = Topic('~/hw/joint_states', JointState, SENSOR_DATA,
                  "ros2_control's state topic (stickslip_ros.rig.hardware): joint 'drive' "
                  "(position y, velocity, effort: the drive spring's force) and 'slider' "
                  '(x2, its velocity, effort: the contact force); measured values once an '
                  'instrument is on')
OUTPUT_TOPICS = (FLOAT_TOPICS + (JOINT_STATES, CONTACT_WRENCH, PHASE, EVENTS_TOPIC, HW_STATES)
                 + tuple(MEASURED_TOPICS.values()) + (CLOCK, DIAGNOSTICS_TOPIC))


class OutgoingMessage(NamedTuple):
    """
    A message on its way out: its topic, the message and its CDR bytes.

    The bytes are serialized once, for DDS, the recording and Foxglove alike.
    """

    topic: Topic
    message: object
    data: bytes


@dataclass(frozen=True)
class InputTopic:
    """
    An input topic and how one of its messages becomes a disturbance.

    ``convert(msg, units)`` returns the dimensionless disturbance, or the one-line reason the
    message is refused (values as sent, with their units).
    """

    topic: Topic
    kind: str
    convert: Callable


def _vector_values(kind, msg, units, to_dimensionless, unit_kind, names):
    """Return the dimensionless kicks of a Vector3 input, or the reason it is refused."""
    for axis in ('x', 'y', 'z'):
        if not math.isfinite(getattr(msg, axis)):
            return f'{kind} {axis} is not finite: {getattr(msg, axis)!r}'
    if msg.z != 0.0:
        return f'{kind} z = {msg.z!r} has no meaning: x acts on mass M, y on mass m'
    values = {}
    for axis, name in zip(('x', 'y'), names):
        raw = getattr(msg, axis)
        value = to_dimensionless(raw)
        if not math.isfinite(value):
            return (f'{kind} {axis} = {raw!r} {units.label(unit_kind)} is out of range '
                    f'({value!r} dimensionless)')
        values[name] = value
    return values


def _impulse(msg, units):
    values = _vector_values('impulse', msg, units, units.to_velocity, 'velocity',
                            ('d_xi1_dot', 'd_xi2_dot'))
    return values if isinstance(values, str) else Impulse(**values)


def _displacement(msg, units):
    values = _vector_values('displacement', msg, units, units.to_position, 'position',
                            ('d_xi1', 'd_xi2'))
    return values if isinstance(values, str) else Displacement(**values)


def _setpoint(msg, units):
    if not math.isfinite(msg.data):
        return f'setpoint is not finite: {msg.data!r}'
    velocity = units.to_velocity(msg.data)
    if not math.isfinite(velocity):
        return (f'setpoint {msg.data!r} {units.label("velocity")} is out of range '
                f'({velocity!r} dimensionless)')
    return Setpoint(velocity=velocity)


def _stop(msg, units):
    return Stop()


HW_COMMANDS = Topic('~/hw/joint_commands', JointState, INPUT,
                    "ros2_control's command topic: the velocity of joint 'drive' is the drive "
                    'setpoint, ramped at |a| (velocity units)')


def input_topics(joints: Joints = Joints()) -> tuple:
    """Return the input topics, the joint commands read with the joint names ``joints``."""
    return INPUT_TOPICS[:-1] + (
        InputTopic(HW_COMMANDS, 'joint_commands',
                   lambda msg, units: command_setpoint(msg, units, joints)),)


INPUT_TOPICS = (
    InputTopic(Topic('~/drive_setpoint', Float64, INPUT,
                     'drive velocity setpoint, ramped at |a| (velocity units)'),
               'setpoint', _setpoint),
    InputTopic(Topic('~/disturbance/stop', Empty, INPUT,
                     "sudden disturbance of section 6: xi2' := 0"), 'stop', _stop),
    InputTopic(Topic('~/disturbance/impulse', Vector3, INPUT,
                     'velocity kick: x on mass M, y on mass m (velocity units)'),
               'impulse', _impulse),
    InputTopic(Topic('~/disturbance/displacement', Vector3, INPUT,
                     'displacement kick: x on mass M, y on mass m (position units)'),
               'displacement', _displacement),
    InputTopic(HW_COMMANDS, 'joint_commands',
               lambda msg, units: command_setpoint(msg, units, Joints())),
)


def stamp(ns: int) -> Time:
    """Return the builtin_interfaces/Time of ``ns`` nanoseconds."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


class MessageBuilder:
    """Build the rig's messages in the units ``units``; ``joints``: the ros2_control joints."""

    def __init__(self, units: Units, joints: Joints = Joints()):
        self.units = units
        self.joints = joints
        self._convert = {'position': units.position, 'velocity': units.velocity,
                         'force': units.force}
        self._seconds_per_tau = units.seconds(1.0)

    def tick(self, snapshot: Snapshot, params: Parameters, events=(),
             clock: bool = True, only=None, measured=None) -> list:
        """
        Return the (Topic, message) pairs of one tick, in publishing order.

        The seven Float64 state topics, joint states, the contact wrench, the phase, one
        ``~/events`` message with the tick's events (if any), ros2_control's joint states,
        the ``~/measured/...`` values, then /clock (if ``clock``).
        ``only``: a collection of topics; those alone are built (None: all).  ``measured``:
        the instruments' values of the tick by quantity, or None (none on: exact values).
        """
        u = self.units
        wanted = (lambda t: True) if only is None else only.__contains__
        out = [(t, Float64(data=float(self._convert[t.unit](getattr(snapshot, t.field)))))
               for t in FLOAT_TOPICS if wanted(t)]
        time_stamp = stamp(u.stamp_ns(snapshot.tau))
        force = u.force(snapshot.contact_force)
        if wanted(JOINT_STATES):
            joints = JointState()
            joints.header.stamp = time_stamp
            joints.header.frame_id = 'rig'
            joints.name = list(JOINT_NAMES)
            joints.position = [u.position(snapshot.xi1), u.position(snapshot.xi2)]
            joints.velocity = [u.velocity(snapshot.xi1_dot), u.velocity(snapshot.xi2_dot)]
            joints.effort = [u.force(drive_force(snapshot, params)), force]
            out.append((JOINT_STATES, joints))
        if wanted(CONTACT_WRENCH):
            wrench = WrenchStamped()
            wrench.header.stamp = time_stamp
            wrench.header.frame_id = 'contact'
            wrench.wrench.force.x = force
            out.append((CONTACT_WRENCH, wrench))
        if wanted(PHASE):
            out.append((PHASE, String(data=MODE_NAMES[snapshot.mode])))
        if events and wanted(EVENTS_TOPIC):
            out.append((EVENTS_TOPIC, self.events(events)))
        if wanted(HW_STATES):
            out.append((HW_STATES, joint_states(snapshot, params, u, self.joints, time_stamp,
                                                measured)))
        read = [(q, t) for q, t in MEASURED_TOPICS.items() if wanted(t)]
        if read:
            if measured is None:
                measured = exact_values(snapshot, params, u)
            out.extend((topic, Float64(data=float(measured[q]))) for q, topic in read
                       if measured[q] is not None)
        if clock and wanted(CLOCK):
            out.append((CLOCK, Clock(clock=time_stamp)))
        return out

    def events(self, events) -> String:
        """Return the ``~/events`` message of a tick's events, one JSON object per line."""
        return String(data=events_text(events, self._seconds_per_tau))


def session_metadata(parameters: dict, params: Parameters, scales: Scales, units: Units,
                     node: str, tau_at_start: float, source: str,
                     diagnostics_sequence: int = 0) -> dict:
    """
    Return the metadata of a session (the ``stickslip_ros/session`` and ``/parameters`` records).

    ``parameters`` are the node's parameters by name (every one, for re-simulation);
    ``source`` says what wrote the file and what its log times mean;
    ``diagnostics_sequence`` is the sequence number the file's first /diagnostics will have.
    """
    physical = PhysicalParameters.from_dimensionless(params, scales)
    return {
        'parameters': dict(parameters),
        'node': node,
        'units': units.system,
        'omega0': repr(scales.omega0),
        'X0': repr(scales.X0),
        'tau_at_start': repr(float(tau_at_start)),
        'physical_parameters': json.dumps(json_safe(vars(physical))),
        'time': source,
        'diagnostics_sequence_at_start': str(int(diagnostics_sequence)),
    }
