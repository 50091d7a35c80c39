"""
Write a batch simulation to a session file in the live node's form (MCAP, rosbag2 layout).

A session of ``stickslip run`` can be opened with the same tools as a recording of the rig node
(``stickslip info``, ``stickslip_ros.load_session``, replay): the same topics, types, frame ids
and joint names as ``stickslip_ros.ros.rig_node`` publishes, one message set per sample:

* /rig/xi1, /rig/xi2, /rig/xi1_dot, /rig/xi2_dot, /rig/contact_force, /rig/drive,
  /rig/drive_velocity: std_msgs/Float64;
* /rig/joint_states: sensor_msgs/JointState, joints 'x1' (mass M) and 'x2' (mass m):
  position, velocity and effort (the drive spring's force on M, and the contact force F);
* /rig/contact_wrench: geometry_msgs/WrenchStamped, force.x = F (frame 'contact');
* /rig/phase: std_msgs/String, 'slip_forward' | 'stick' | 'slip_backward';
* /rig/events: std_msgs/String, JSON of Event.as_dict() plus 't' (seconds) and
  'stick_count', written at the event's exact tau;
* /clock: rosgraph_msgs/Clock, the simulation time.

Time stamps.  A live session stamps messages with the simulation time t = tau/omega0
(``publish_time`` and header stamps) and records them at the wall time of publication
(``log_time``).  A batch run has no wall clock of its own: ``log_time`` is the wall time at the
start of the write plus the simulated seconds, so that log_time - first log_time equals the
simulation time, and ``publish_time`` is the simulation time, as in a live session.
Values are dimensionless (the paper's xi, xi', F) unless ``units='si'``; the scales are the
node's defaults (m = 1 kg, k = 1e4 N/m, R_S = 10 N, so omega0 = 100 rad/s) unless given.
"""

import json
import time

import numpy as np

from stickslip_ros.core import MODE_NAMES, PhysicalParameters, Scales, STICK
from stickslip_ros.rig.topics import FLOAT_TOPICS, JOINT_NAMES, json_safe, NAMESPACE
from stickslip_ros.rig.units import Units
from stickslip_ros.sessions import SessionWriter

DEFAULT_SCALES = Scales(m=1.0, k=1e4, R_S=10.0)


def _stamp(ns):
    from builtin_interfaces.msg import Time
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def session_metadata(params, scales, units, perturbation=None, extra=None):
    """Return metadata in the node's layout: 'parameters' (ROS names) and the session keys."""
    parameters = dict(params.as_dict())
    parameters.update({'m': scales.m, 'k': scales.k, 'R_S': scales.R_S, 'units': units.system,
                       'perturbation_size': perturbation.size if perturbation else 0.0,
                       'perturbation_seed': perturbation.seed if perturbation else 0})
    physical = PhysicalParameters.from_dimensionless(params, scales)
    metadata = {
        'parameters': parameters,
        'node': NAMESPACE,
        'units': units.system,
        'omega0': repr(scales.omega0),
        'X0': repr(scales.X0),
        'tau_at_start': repr(0.0),
        'physical_parameters': json.dumps(json_safe(vars(physical))),
        'time': 'log time = wall time at the start of the batch write + simulation time; '
                'publish time = simulation time',
        'source': 'batch (stickslip run)',
    }
    metadata.update(extra or {})
    return metadata


def write_session(path, run, scales=None, units='dimensionless', start_wall_ns=None,
                  metadata=None, compression='zstd'):
    """
    Write a stickslip_ros.core.integrator.Run to ``path``; returns the number of messages.

    Every sample of ``run.samples`` becomes one tick's message set; every event one
    /rig/events message at its own tau.
    """
    from geometry_msgs.msg import WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    scales = scales or DEFAULT_SCALES
    u = Units(scales, units)
    p = run.params
    start = time.time_ns() if start_wall_ns is None else int(start_wall_ns)
    meta = session_metadata(p, scales, u, run.perturbation, metadata)
    s = run.samples
    convert = {'position': u.position, 'velocity': u.velocity, 'force': u.force}
    columns = [(f'{NAMESPACE}/{topic}', convert[kind](np.asarray(getattr(s, field), float)))
               for topic, field, kind in FLOAT_TOPICS]
    xi1, xi2 = u.position(s.xi1), u.position(s.xi2)
    v1, v2 = u.velocity(s.xi1_dot), u.velocity(s.xi2_dot)
    if p.model == 'two_mass':
        drive_force = u.force(p.sigma * (s.eta - s.xi1))   # K (y - x1) on M
    else:
        drive_force = u.force(s.xi1 - s.xi2)               # one-mass: xi1 is the drive
    force = u.force(s.contact_force)
    events = sorted(((e.tau, i, e) for i, e in enumerate(run.events)), key=lambda x: x[:2])
    stick_counts = []
    count = 0
    for e in run.events:
        if e.mode_after == STICK and e.mode_before != STICK:
            count += 1
        stick_counts.append(count)
    writer = SessionWriter(path, meta, compression=compression)
    n = 0
    try:
        # channels in the node's order, /rig/events too when there is no event
        for topic, _, _ in FLOAT_TOPICS:
            writer.add_channel(f'{NAMESPACE}/{topic}', Float64)
        for topic, msg_type in (('joint_states', JointState), ('contact_wrench', WrenchStamped),
                                ('phase', String), ('events', String)):
            writer.add_channel(f'{NAMESPACE}/{topic}', msg_type)
        writer.add_channel('/clock', Clock)
        k = 0
        for i, tau in enumerate(np.asarray(s.tau, float)):
            while k < len(events) and events[k][0] <= tau:
                n += _write_event(writer, events[k][2], stick_counts[events[k][1]], u, start,
                                  String)
                k += 1
            sim_ns = u.stamp_ns(float(tau))
            log_ns = start + sim_ns
            stamp = _stamp(sim_ns)
            for topic, values in columns:
                writer.write(topic, Float64(data=float(values[i])), log_ns, sim_ns)
            joints = JointState()
            joints.header.stamp = stamp
            joints.header.frame_id = 'rig'
            joints.name = list(JOINT_NAMES)
            joints.position = [float(xi1[i]), float(xi2[i])]
            joints.velocity = [float(v1[i]), float(v2[i])]
            joints.effort = [float(drive_force[i]), float(force[i])]
            writer.write(f'{NAMESPACE}/joint_states', joints, log_ns, sim_ns)
            wrench = WrenchStamped()
            wrench.header.stamp = stamp
            wrench.header.frame_id = 'contact'
            wrench.wrench.force.x = float(force[i])
            writer.write(f'{NAMESPACE}/contact_wrench', wrench, log_ns, sim_ns)
            writer.write(f'{NAMESPACE}/phase', String(data=MODE_NAMES[int(s.mode[i])]), log_ns,
                         sim_ns)
            writer.write('/clock', Clock(clock=stamp), log_ns, sim_ns)
            n += len(columns) + 4
        while k < len(events):
            n += _write_event(writer, events[k][2], stick_counts[events[k][1]], u, start, String)
            k += 1
    except BaseException:
        writer.close()
        raise
    writer.close()
    return n


def _write_event(writer, event, stick_count, units, start, string_type):
    record = event.as_dict()
    record['t'] = units.seconds(event.tau)
    record['stick_count'] = stick_count
    sim_ns = units.stamp_ns(event.tau)
    writer.write(f'{NAMESPACE}/events', string_type(data=json.dumps(json_safe(record),
                                                                    allow_nan=False)),
                 start + sim_ns, sim_ns)
    return 1
