"""
Every number the rig publishes, against the physics, and its recording read by others' tools.

One lockstep run of a rig in SI units with scales of its own (m = 2 kg, k = 8 kN/m,
R_S = 4 N: omega0 and X0 are no round numbers, so a unit or scale mixed up shows), law II with
the harmonic drive of section 7, a sudden stop (section 6) and a velocity kick.  Expected
values are worked out here, not taken from the node's code:

* the scales of section 3, written out: omega0 = sqrt(k/m), X0 = R_S/k, x = xi X0,
  x' = xi' X0 omega0, forces F R_S, K = sigma k, t = tau / omega0;
* the state at tau = 0 is the trivial solution of eq. (11), eq. (13);
* the drive is eq. (7), its velocity eq. (7)'s derivative;
* the contact force is eq. (10) of the state: -rho + 2 D* xi2' sliding, xi2* - xi1 - 2 D xi1'
  sticking;
* the drive spring's force on M is K (y - x1) (eq. 3's right-hand side);
* the masses' motion between those instants is the batch integrator's (``simulate``) at the
  same tau, with the disturbances at the tau the rig reported applying them.

The run is recorded; the file is read with mcap's own reader (CRCs validated) and decoded
with ``mcap_ros2``, and replayed to a subscriber that must receive every reliable message in
order.
"""

import collections
import json
import math
import os
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3, WrenchStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rig_harness import Harness
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, String
from std_srvs.srv import SetBool

from stickslip_ros.core import Impulse, Parameters, simulate, Stop
from stickslip_ros.rig.events import event_records

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# The rig's scales [SI] and the groups of the paper (section 4, law II; u, alpha of section 7).
M_KG, K_N_PER_M, R_S_N = 2.0, 8000.0, 4.0
MU, SIGMA, D, V, A, U, ALPHA, RHO, D_STAR = (5.0, 10.0, 0.01, 0.3 * math.pi, -0.001, 0.1,
                                             0.85, 0.75, 0.0)
TICK_RATE = 50.0
# Section 3.
OMEGA0 = math.sqrt(K_N_PER_M / M_KG)          # rad/s
X0 = R_S_N / K_N_PER_M                        # m
DTAU = OMEGA0 / TICK_RATE                     # one tick at real_time_factor 1
KICK_M_PER_S = 0.01                           # the velocity kick on m [m/s]
STOP_AT, KICK_AT, STEPS = 8, 20, 32           # ticks
# Relative tolerance on the published values (the rig's own runs agree to ~1e-12).
TOL = 1e-9


def ns(tau):
    """Stamp of a tau [ns]: t = tau / omega0."""
    return round(tau / OMEGA0 * 1e9)


def drive(tau):
    """Eq. (7): the drive eta and its velocity eta' (before the drive stop, -v/a)."""
    assert tau < -V / A
    return (V * tau + A * tau ** 2 / 2 + U * math.sin(ALPHA * tau),
            V + A * tau + U * ALPHA * math.cos(ALPHA * tau))


def contact_force(xi1, xi2, xi1_dot, xi2_dot):
    """Eq. (10): the contact force of a state (xi2' = 0: sticking)."""
    if xi2_dot == 0.0:
        return xi2 - xi1 - 2 * D * xi1_dot
    return -RHO + 2 * D_STAR * xi2_dot


def expected_si(xi1, xi2, xi1_dot, xi2_dot, tau):
    """Return the published quantities of a dimensionless state at tau, in SI (section 3)."""
    eta, eta_dot = drive(tau)
    force = contact_force(xi1, xi2, xi1_dot, xi2_dot) * R_S_N
    return {
        'xi1': xi1 * X0, 'xi2': xi2 * X0,
        'xi1_dot': xi1_dot * X0 * OMEGA0, 'xi2_dot': xi2_dot * X0 * OMEGA0,
        'contact_force': force, 'drive': eta * X0, 'drive_velocity': eta_dot * X0 * OMEGA0,
        # K (y - x1), K = sigma k
        'drive_force': SIGMA * K_N_PER_M * (eta * X0 - xi1 * X0),
        'phase': 'stick' if xi2_dot == 0.0 else 'slip_forward',
    }


def trivial_solution_at_zero():
    """Eqs. (11), (13): xi1, xi2, xi1', xi2' of the trivial solution at tau = 0."""
    xi1 = -((1 + MU) * A + RHO - 2 * D_STAR * (V + 2 * D_STAR * A * (1 + SIGMA) / SIGMA)) / SIGMA
    xi2 = -(1 + SIGMA) / SIGMA * (
        (1 + SIGMA + MU) * A / (1 + SIGMA) + RHO
        - 2 * D_STAR * (V + 2 * A * (D_STAR * (1 + SIGMA) / SIGMA - D * SIGMA / (1 + SIGMA))))
    return xi1, xi2, V + 2 * D_STAR * A / SIGMA, V + 2 * D_STAR * A * (1 + SIGMA) / SIGMA


def close(value, expected, scale):
    return abs(value - expected) <= TOL * (abs(expected) + scale)


SCALE = {'xi1': X0, 'xi2': X0, 'drive': X0, 'xi1_dot': X0 * OMEGA0, 'xi2_dot': X0 * OMEGA0,
         'drive_velocity': X0 * OMEGA0, 'contact_force': R_S_N, 'drive_force': R_S_N}


FLOAT_TOPICS = ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'contact_force', 'drive', 'drive_velocity')
WAIT_S = 15.0     # hang guard for a value that should arrive within a few republications


def planned_run():
    """Return the batch run of the planned inputs and its expected published values per tick."""
    kick = KICK_M_PER_S / (X0 * OMEGA0)
    run = simulate(Parameters.paper(law='II').replace(u=U), STEPS * DTAU, dt=DTAU,
                   disturbances=[Stop(tau=STOP_AT * DTAU),
                                 Impulse(tau=KICK_AT * DTAU, d_xi1_dot=0.0, d_xi2_dot=kick)])
    s = run.samples
    assert len(s.tau) == STEPS + 1
    return run, [expected_si(s.xi1[i], s.xi2[i], s.xi1_dot[i], s.xi2_dot[i], s.tau[i])
                 for i in range(STEPS + 1)]


def read_unstamped(rig, want, wrong):
    """
    Read the Float64 topics and the phase after a step: each once it shows its expected value.

    A paused rig republishes its tick, so a right mapping shows the value within a few
    republications; one that never shows it is kept as wrong (with the last value seen) and
    not waited for again.
    """
    got = {}
    for name in FLOAT_TOPICS + ('phase',):
        series = rig.phases if name == 'phase' else rig.floats[name]
        start = max(0, len(series) - 3)

        def right(series=series, start=start, name=name):
            if name == 'phase':
                return any(p == want['phase'] for p in series[start:])
            return any(close(v, want[name], SCALE[name]) for v in series[start:])
        if name not in wrong:
            try:
                rig.spin_until(right, timeout=WAIT_S, what=name)
                got[name] = want[name]
                continue
            except AssertionError:
                wrong.add(name)
        rig.spin_until(lambda series=series: series, timeout=WAIT_S, what=name)
        got[name] = series[-1]
    return got


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    """Run the rig once, recording; yield what it published and what the physics says."""
    path = tmp_path_factory.mktemp('published') / 'run.mcap'
    run, expected = planned_run()
    context = Context()
    rclpy.init(context=context)
    rig = Harness(context, units='si', m=M_KG, k=K_N_PER_M, R_S=R_S_N, u=U,
                  tick_rate=TICK_RATE, record_path=str(path))
    try:
        initial = rig.joint_at(0)
        assert rig.call(rig.srv_record, SetBool.Request(data=True)).success
        taus, unstamped, wrong, events = [0.0], {}, set(), {}
        for k in range(1, STEPS + 1):
            taus.append(rig.step())
            if k == STOP_AT:
                rig.pub_stop.publish(Empty())
                events['stop'] = rig.wait_event('disturbance', type='stop')
            if k == KICK_AT:
                rig.pub_impulse.publish(Vector3(x=0.0, y=KICK_M_PER_S, z=0.0))
                events['impulse'] = rig.wait_event('disturbance', type='impulse')
            unstamped[k] = read_unstamped(rig, expected[k], wrong)
        # The file holds a /diagnostics too: the second after this call was published after it.
        rig.diagnostics_after()
        rig.diagnostics_after()
        response = rig.call(rig.srv_record, SetBool.Request(data=False))
        assert response.success, response.message
        yield {'expected': expected, 'run': run, 'path': path, 'taus': taus,
               'initial': initial, 'unstamped': unstamped, 'events': events,
               'joints': list(rig.joints), 'wrench': list(rig.wrench),
               'clock': list(rig.clock), 'all_events': list(rig.events)}
    finally:
        rig.destroy()
        context.try_shutdown()


def stamped(session, key, stamp):
    """Return the messages of ``key`` (joints, wrench, clock) stamped ``stamp``, +-1 ns."""
    return [m for m in session[key] if abs((m if key == 'clock' else m[0]) - stamp) <= 1]


# At a disturbance's tick the state before and after it share a stamp: compared elsewhere.
STAMPED_TICKS = [k for k in range(1, STEPS + 1) if k not in (STOP_AT, KICK_AT)]


def test_the_inputs_were_applied_where_the_batch_run_has_them(session):
    taus, events = session['taus'], session['events']
    # ~/step answers 'tau=...' to 10 significant digits; the events carry tau in full.
    assert taus == pytest.approx(DTAU * np.arange(STEPS + 1), rel=1e-9, abs=1e-12)
    assert events['stop']['tau'] == pytest.approx(STOP_AT * DTAU, rel=1e-12)
    assert events['impulse']['tau'] == pytest.approx(KICK_AT * DTAU, rel=1e-12)
    # The kick in m/s became xi2' += 0.01 / (X0 omega0).
    assert events['impulse']['d_xi2_dot'] == pytest.approx(KICK_M_PER_S / (X0 * OMEGA0),
                                                           rel=1e-12)


def test_the_run_has_both_phases_of_eq_10(session):
    # Otherwise the contact force would be checked on one branch of eq. (10) only.
    phases = {e['phase'] for e in session['expected']}
    assert phases == {'stick', 'slip_forward'}
    # The oracle's own contact force agrees with eq. (10) of its state.
    run = session['run']
    forces = [e['contact_force'] / R_S_N for e in session['expected']]
    np.testing.assert_allclose(run.samples.contact_force, forces, rtol=0, atol=1e-12)


def test_the_state_at_tau_0_is_the_trivial_solution_in_si(session):
    stamp, position, velocity, effort = session['initial']
    xi1, xi2, xi1_dot, xi2_dot = trivial_solution_at_zero()
    want = expected_si(xi1, xi2, xi1_dot, xi2_dot, 0.0)
    assert stamp == 0
    got = {'xi1': position[0], 'xi2': position[1], 'xi1_dot': velocity[0],
           'xi2_dot': velocity[1], 'drive_force': effort[0], 'contact_force': effort[1]}
    for name, value in got.items():
        assert close(value, want[name], SCALE[name]), (name, value, want[name])


def test_joint_states_wrench_and_clock_of_every_tick_are_the_physics(session):
    expected, taus = session['expected'], session['taus']
    for k in STAMPED_TICKS:
        stamp, want = ns(k * DTAU), expected[k]
        joints, wrenches = stamped(session, 'joints', stamp), stamped(session, 'wrench', stamp)
        assert joints and wrenches, f'tick {k}: no message stamped {stamp}'
        for _, position, velocity, effort in joints:
            got = {'xi1': position[0], 'xi2': position[1], 'xi1_dot': velocity[0],
                   'xi2_dot': velocity[1], 'drive_force': effort[0], 'contact_force': effort[1]}
            for name, value in got.items():
                assert close(value, want[name], SCALE[name]), (k, name, value, want[name])
        for _, force_x in wrenches:
            assert close(force_x, want['contact_force'], R_S_N), (k, force_x)
    # /clock is the simulation time t = tau / omega0, and only the run's ticks.
    clocks = session['clock']
    assert {ns(k * DTAU) for k in STAMPED_TICKS} <= set(clocks) | {
        c + 1 for c in clocks} | {c - 1 for c in clocks}
    assert all(min(abs(c - t / OMEGA0 * 1e9) for t in taus) <= 1 for c in clocks)


def test_the_float64_topics_and_the_phase_of_every_tick_are_the_physics(session):
    expected = session['expected']
    for k, got in session['unstamped'].items():
        for name, value in got.items():
            if name == 'phase':
                assert value == expected[k]['phase'], (k, value)
            else:
                assert close(value, expected[k][name], SCALE[name]), (
                    k, name, value, expected[k][name])


# ------------------------------------------------------------ the recording, read by others

TYPES = {'std_msgs/msg/Float64': Float64, 'std_msgs/msg/String': String,
         'std_msgs/msg/Empty': Empty, 'geometry_msgs/msg/Vector3': Vector3,
         'rosgraph_msgs/msg/Clock': Clock, 'sensor_msgs/msg/JointState': JointState,
         'geometry_msgs/msg/WrenchStamped': WrenchStamped,
         'diagnostic_msgs/msg/DiagnosticArray': DiagnosticArray}


def read_with_mcap(path):
    """Read every message of a file with mcap's reader (CRCs checked) and mcap_ros2."""
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        header = reader.get_header()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        summary = reader.get_summary()
        # topic -> [(publish_time, decoded, raw, type name, channel metadata)]; every channel,
        # also those without a message
        messages = {c.topic: [] for c in summary.channels.values()}
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=False):
            messages[channel.topic].append((message.publish_time, decoded, message.data,
                                            schema.name, channel.metadata))
    return header, metadata, messages, types


def test_the_recording_read_by_mcap_and_mcap_ros2_holds_the_physics(session):
    header, metadata, messages, _ = read_with_mcap(session['path'])
    assert header.profile == 'ros2'                       # rosbag2's MCAP form
    assert metadata['rosbag2'] == {'ROS_DISTRO': 'jazzy'}
    # Every tick of the run, every state topic.
    for topic in ['/rig/' + t for t in FLOAT_TOPICS] + ['/rig/joint_states',
                                                        '/rig/contact_wrench', '/rig/phase',
                                                        '/clock']:
        times = {t for t, *_ in messages[topic]}
        assert {ns(k * DTAU) for k in range(1, STEPS + 1)} <= times, topic
        assert all('reliability: best_effort' in m['offered_qos_profiles']
                   for *_, m in messages[topic])
    expected = session['expected']
    for k in STAMPED_TICKS:
        want, stamp = expected[k], ns(k * DTAU)
        for name in FLOAT_TOPICS:
            values = [d.data for t, d, *_ in messages['/rig/' + name] if t == stamp]
            assert values and all(close(v, want[name], SCALE[name]) for v in values), (
                k, name, values, want[name])
        for t, joints, *_ in messages['/rig/joint_states']:
            if t == stamp:
                assert list(joints.name) == ['x1', 'x2']
                got = [*joints.position, *joints.velocity, *joints.effort]
                names = ['xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'drive_force', 'contact_force']
                assert all(close(g, want[n], SCALE[n]) for g, n in zip(got, names)), (k, got)
                assert abs(joints.header.stamp.sec * 10**9 + joints.header.stamp.nanosec
                           - stamp) <= 1
        assert all(close(w.wrench.force.x, want['contact_force'], R_S_N)
                   for t, w, *_ in messages['/rig/contact_wrench'] if t == stamp)
        assert all(p.data == want['phase'] for t, p, *_ in messages['/rig/phase'] if t == stamp)
        assert all(abs(c.clock.sec * 10**9 + c.clock.nanosec - t) <= 1
                   for t, c, *_ in messages['/clock'])
    # The inputs, as sent, at the simulation time they took effect.
    (stop,) = messages['/rig/disturbance/stop']
    (kick,) = messages['/rig/disturbance/impulse']
    assert stop[0] == ns(STOP_AT * DTAU) and stop[3] == 'std_msgs/msg/Empty'
    assert kick[0] == ns(KICK_AT * DTAU)
    assert (kick[1].x, kick[1].y, kick[1].z) == (0.0, KICK_M_PER_S, 0.0)
    # The events the DDS reader got, one JSON object per line, the same in the file.
    recorded = [e for _, m, *_ in messages['/rig/events'] for e in event_records(m.data)]
    assert recorded == session['all_events']
    assert [e['type'] for e in recorded if e['kind'] == 'disturbance'] == ['stop', 'impulse']


def test_the_recordings_metadata_gives_the_rigs_physical_parameters(session):
    _, metadata, _, _ = read_with_mcap(session['path'])
    info = metadata['stickslip_ros/session']
    assert info['units'] == 'si' and info['node'] == '/rig'
    assert float(info['omega0']) == OMEGA0 and float(info['X0']) == X0
    physical = json.loads(info['physical_parameters'])
    # Section 3's definitions, backwards: M = mu m, K = sigma k, d = 2 D m omega0, ...
    want = {'M': MU * M_KG, 'm': M_KG, 'k': K_N_PER_M, 'K': SIGMA * K_N_PER_M,
            'd': 2 * D * M_KG * OMEGA0, 'R_S': R_S_N, 'R_D': RHO * R_S_N,
            'C': 2 * D_STAR * M_KG * OMEGA0, 'V': V * X0 * OMEGA0, 'A': A * X0 * OMEGA0 ** 2,
            'U': U * X0, 'Omega': ALPHA * OMEGA0}
    assert physical == pytest.approx(want, rel=1e-12)
    parameters = metadata['stickslip_ros/parameters']
    assert json.loads(parameters['law']) == 'II' and float(parameters['u']) == U


def test_the_recording_replayed_reaches_a_subscriber_every_reliable_message_in_order(
        session, rclpy_context):
    _, _, messages, types = read_with_mcap(session['path'])
    reliable = {t for t, ms in messages.items()
                if ms and 'reliability: reliable' in ms[0][4]['offered_qos_profiles']}
    assert {'/rig/events', '/diagnostics', '/rig/disturbance/stop',
            '/rig/disturbance/impulse'} <= reliable
    node = rclpy.create_node('replay_reader', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    received = collections.defaultdict(list)
    for topic, type_name in types.items():
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE if topic in reliable
                         else ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(TYPES[type_name], '/replayed' + topic,
                                 lambda data, t=topic: received[t].append(data), qos, raw=True)
    proc = subprocess.Popen(
        [sys.executable, '-m', 'stickslip_ros.ros.replay', str(session['path']), '--rate',
         'max', '--prefix', '/replayed', '--wait-for-subscribers', '30'],
        cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120.0        # hang guard
        while proc.poll() is None or any(len(received[t]) < len(messages[t])
                                         for t in reliable):
            assert time.monotonic() < deadline, 'timed out waiting for the replay'
            executor.spin_once(timeout_sec=0.01)
    finally:
        if proc.poll() is None:
            proc.kill()
        output = proc.communicate()[0]
        executor.shutdown()
        node.destroy_node()
    assert proc.returncode == 0, output

    def decode(topic, raw):
        return [deserialize_message(r, TYPES[types[topic]]) for r in raw]
    for topic in reliable:
        # Every one, in order (compared decoded: DDS pads a CDR payload to 4 bytes).
        assert decode(topic, received[topic]) == decode(
            topic, [m[2] for m in messages[topic]]), topic
    for topic in set(types) - reliable:
        # Best effort may lose some on a busy machine: what came is the recording's, in order.
        got, recorded = decode(topic, received[topic]), iter(decode(
            topic, [m[2] for m in messages[topic]]))
        assert all(any(g == r for r in recorded) for g in got), topic
