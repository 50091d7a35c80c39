"""
ros2_control's topic interface of the rig: a plain rclpy node plays JointStateTopicSystem.

``ros-controls/topic_based_hardware_interfaces``' ``JointStateTopicSystem`` publishes its
commands with ``rclcpp::QoS(1)`` (reliable, keep last 1, volatile) as a ``sensor_msgs/JointState``
whose ``name[]`` lists every joint of its ros2_control tag and whose ``velocity[]`` holds the
values of the joints with a velocity command interface only: with ``drive`` (velocity command)
and ``slider`` (states only), ``name=['drive', 'slider'], position=[], velocity=[v], effort=[]``.
With ``trigger_joint_command_threshold: -1`` it sends one every cycle, the same value over and
over while the controller's command holds.  It reads states with ``rclcpp::SensorDataQoS()``
(best effort, keep last 5) by joint name.  The stand-in here does exactly that, and a velocity
controller's part: a profile of commanded velocities, one command a cycle.
"""

import math

import pytest
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from sensor_msgs.msg import JointState

from stickslip_ros.core import Parameters, Setpoint, simulate
from stickslip_ros.rig import messages

# JointStateTopicSystem's command publisher: rclcpp::QoS(1)
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
A = -0.01        # drive deceleration of these rigs: the ramp runs at 0.01 per tau
DTAU = 2.0       # 50 Hz ticks at omega0 = 100 rad/s, real time: 2 tau a tick


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class HardwareInterface:
    """JointStateTopicSystem's side, on the rig's context and executor."""

    def __init__(self, rig, commands='/rig/hw/joint_commands', states='/rig/hw/joint_states',
                 joints=('drive', 'slider')):
        import rclpy
        self.rig = rig
        self.joints = joints
        self.node = rclpy.create_node('joint_state_topic_system', context=rig.context)
        rig.executor.add_node(self.node)
        self.pub = self.node.create_publisher(JointState, commands, COMMAND_QOS)
        self.states = {}      # stamp ns -> {joint: (position, velocity, effort)}
        self.node.create_subscription(JointState, states, self._on_state,
                                      qos_profile_sensor_data)
        rig.spin_until(lambda: self.pub.get_subscription_count() > 0 and self.states,
                       what='the hardware interface discovering the rig')

    def _on_state(self, msg):
        # as read(): a joint found by its name, position[i] by the name's index
        self.states[stamp_ns(msg.header.stamp)] = {
            name: (msg.position[i], msg.velocity[i] if msg.velocity else math.nan,
                   msg.effort[i] if msg.effort else math.nan)
            for i, name in enumerate(msg.name)}

    def command(self, velocity):
        """Publish one cycle's command, laid out as write() lays it out."""
        msg = JointState()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.name = list(self.joints)            # every joint of the ros2_control tag
        msg.velocity = [float(velocity)]        # only the joints with a velocity command
        self.pub.publish(msg)

    def state_at(self, ns):
        self.rig.spin_until(lambda: ns in self.states, what=f'hw joint_states stamped {ns}')
        return self.states[ns]

    def destroy(self):
        self.rig.executor.remove_node(self.node)
        self.node.destroy_node()


def stamp(rig, tau):
    """Return the stamp [ns] of the rig's messages at ``tau``."""
    return rig.rig._units.stamp_ns(tau)


def hw_events(rig, kind):
    return [e for e in rig.events
            if e['kind'] == kind and e.get('input_topic') == '~/hw/joint_commands']


def ramp(v0, target, rate, dtau):
    """Return the drive velocity dtau after a setpoint change at v0 (eq. 7's ramp at |a|)."""
    if abs(target - v0) <= rate * dtau:
        return target
    return v0 + math.copysign(rate * dtau, target - v0)


@pytest.fixture
def rig_and_hw(make_rig):
    rig = make_rig(a=A)
    hw = HardwareInterface(rig)
    yield rig, hw
    hw.destroy()


def test_the_state_topic_has_sensor_data_qos_and_both_joints_by_name(rig_and_hw):
    rig, hw = rig_and_hw
    qos = rig.rig._pubs[messages.HW_STATES].qos_profile
    assert (qos.reliability, qos.history, qos.depth, qos.durability) == (
        ReliabilityPolicy.BEST_EFFORT, HistoryPolicy.KEEP_LAST, 5, DurabilityPolicy.VOLATILE)
    tau = rig.step(3)
    ns = stamp(rig, tau)
    state = hw.state_at(ns)
    assert set(state) == {'drive', 'slider'}
    _, position, velocity, effort = rig.joint_at(ns)      # x1, x2 on ~/joint_states
    y, y_dot, drive_force = state['drive']
    # at tau = 6 the drive runs at v + a tau (the paper's v = 0.3 pi, ramping at a = -0.01)
    assert y_dot == pytest.approx(0.3 * math.pi + A * tau, abs=1e-12)
    assert drive_force == pytest.approx(10.0 * (y - position[0]), rel=1e-12)   # sigma (y - x1)
    assert state['slider'] == pytest.approx((position[1], velocity[1], effort[1]), abs=0)


def test_a_velocity_profile_drives_the_rig_ramped_at_a(rig_and_hw):
    rig, hw = rig_and_hw
    # (commanded velocity, cycles): up, down past the start, back; one command a cycle
    profile = [(1.0, 6), (0.8, 14), (0.9, 8)]
    applied = []          # (tau, velocity) of each command the rig applied
    read = []             # (tau, drive velocity read back by name)
    tau = 0.0
    for velocity, cycles in profile:
        for _ in range(cycles):
            hw.command(velocity)
            count = len(applied) + 1
            rig.spin_until(lambda: len(hw_events(rig, 'disturbance')) >= count,
                           what='the command applied')
            event = hw_events(rig, 'disturbance')[count - 1]
            assert event['type'] == 'setpoint' and event['velocity'] == velocity
            assert event['tau'] == tau            # applied at the tick boundary it waited for
            applied.append((event['tau'], velocity))
            tau = rig.step(1)
            read.append((tau, hw.state_at(stamp(rig, tau))['drive'][1]))
    # The ramp at |a| = 0.01 per tau, worked out by hand: from 0.3 pi at tau = 0 to 1.0 (up
    # 0.0575, 5.75 tau), down to 0.8 (20 tau), up to 0.9 (10 tau); 2 tau a tick.
    expected, v = [], 0.3 * math.pi
    for velocity, cycles in profile:
        for _ in range(cycles):
            v = ramp(v, velocity, 0.01, DTAU)
            expected.append(v)
    assert [r[1] for r in read] == pytest.approx(expected, abs=1e-12)
    assert [read[2][1], read[19][1], read[-1][1]] == pytest.approx([1.0, 0.8, 0.9], abs=1e-12)
    # and as the batch integrator says, with the setpoints at the ticks the rig applied them
    run = simulate(Parameters.paper(law='II').replace(a=A), tau_end=read[-1][0], dt=DTAU,
                   disturbances=[Setpoint(tau=t, velocity=v) for t, v in applied])
    assert [r[1] for r in read] == pytest.approx(
        [run.samples.eta_dot[round(t / DTAU)] for t, _ in read], abs=1e-12)
    # every command counted as applied; the `setpoint` parameter shows the last
    assert rig.get_parameters('setpoint') == {'setpoint': 0.9}


@pytest.mark.parametrize('fields, words', [
    ({'name': ['drive', 'slider', 'elbow'], 'velocity': [0.5]}, "unknown joint(s) 'elbow'"),
    ({'name': ['slider'], 'velocity': [0.5]}, "has no 'drive' joint"),
    ({'name': ['drive', 'drive'], 'velocity': [0.5]}, 'names a joint twice'),
    ({'name': ['drive', 'slider'], 'velocity': [0.5, 0.0]}, '2 velocity value(s)'),
    ({'name': ['drive', 'slider'], 'velocity': []}, '0 velocity value(s)'),
    ({'name': ['drive', 'slider'], 'velocity': [0.5], 'position': [1.0]}, '1 position value'),
    ({'name': ['drive', 'slider'], 'velocity': [0.5], 'effort': [1.0, 2.0]},
     '2 effort value'),
    ({'name': ['drive', 'slider'], 'velocity': [math.nan]}, 'is not finite: nan'),
    ({'name': ['drive', 'slider'], 'velocity': [math.inf]}, 'is not finite: inf'),
])
def test_a_bad_command_is_refused_with_its_reason_and_counted(rig_and_hw, fields, words):
    rig, hw = rig_and_hw
    before = rig.diagnostics_after()
    hw.pub.publish(JointState(**fields))
    rig.spin_until(lambda: hw_events(rig, 'rejected'), what='the refusal')
    event, = hw_events(rig, 'rejected')
    assert event['input'] == 'joint_commands' and words in event['reason'], event['reason']
    rig.spin_until(lambda: int(rig.diagnostics[-1]['inputs_rejected'])
                   == int(before['inputs_rejected']) + 1, what='the refusal counted')
    assert not hw_events(rig, 'disturbance')
    assert rig.get_parameters('setpoint') == {'setpoint': 0.0}    # nothing changed
    tau = rig.step(1)
    assert hw.state_at(stamp(rig, tau))['drive'][1] == pytest.approx(
        0.3 * math.pi + A * tau, abs=1e-12)


def test_joint_names_are_parameters(make_rig):
    rig = make_rig(hw_drive_joint='motor', hw_slider_joint='carriage')
    hw = HardwareInterface(rig, joints=('motor', 'carriage'))
    try:
        assert set(hw.states[max(hw.states)]) == {'motor', 'carriage'}
        hw.command(0.5)
        rig.spin_until(lambda: hw_events(rig, 'disturbance'), what='the command applied')
        assert hw_events(rig, 'disturbance')[0]['velocity'] == 0.5
        hw.pub.publish(JointState(name=['drive'], velocity=[0.5]))
        rig.spin_until(lambda: hw_events(rig, 'rejected'), what='the refusal')
        assert "unknown joint(s) 'drive'" in hw_events(rig, 'rejected')[0]['reason']
    finally:
        hw.destroy()


def test_two_joints_of_one_name_do_not_start():
    from stickslip_ros.rig.hardware import Joints
    assert Joints('drive', 'drive').refusal() == (
        "the drive and slider joints need two names, both are 'drive'")
    assert Joints('', 'slider').refusal() == "the drive joint needs a name, got ''"
    assert Joints().refusal() is None


def test_a_session_driven_through_ros2_control_resimulates_exactly(make_rig, tmp_path):
    from stickslip_ros.sessions.resim import resimulate
    path = tmp_path / 'hw.mcap'
    rig = make_rig(a=A, record=True, record_path=str(path))
    hw = HardwareInterface(rig)
    try:
        for velocity in (1.0, 1.0, 0.5):
            hw.command(velocity)
            count = len(hw_events(rig, 'disturbance')) + 1
            rig.spin_until(lambda: len(hw_events(rig, 'disturbance')) >= count,
                           what='the command applied')
            rig.step(2)
        hw.pub.publish(JointState(name=['drive', 'slider'], velocity=[math.nan]))
        rig.spin_until(lambda: hw_events(rig, 'rejected'), what='the refusal')
        rig.step(2)
    finally:
        hw.destroy()
        rig.destroy()
    report = resimulate(path)
    assert report.ok, str(report)
    # the three commands and the refused one, each matched to the event of its application
    assert report.inputs_recorded == report.inputs_matched == 4
    assert report.actions == {'setpoint': 3, 'rejected': 1}
    count = report.topics['/rig/hw/joint_states']
    assert count.compared == report.samples > 8 and not count.missing and not count.extra
    assert report.deviations['/rig/hw/joint_states drive velocity'].max_abs == 0.0


def test_the_ros2_control_tag_is_what_the_rig_speaks(repo_root):
    import xml.etree.ElementTree as ET
    import yaml
    tag = ET.parse(repo_root / 'config' / 'stickslip_rig.ros2_control.xacro').find(
        './/ros2_control')
    hardware = tag.find('hardware')
    assert hardware.findtext('plugin') == (
        'joint_state_topic_hardware_interface/JointStateTopicSystem')
    params = {p.get('name'): p.text for p in hardware.findall('param')}
    assert params == {'joint_commands_topic': '${rig}/hw/joint_commands',
                      'joint_states_topic': '${rig}/hw/joint_states',
                      'trigger_joint_command_threshold': '-1',
                      'sum_wrapped_joint_states': 'false'}
    joints = {j.get('name'): ([c.get('name') for c in j.findall('command_interface')],
                              [s.get('name') for s in j.findall('state_interface')])
              for j in tag.findall('joint')}
    assert joints == {'${drive}': (['velocity'], ['position', 'velocity', 'effort']),
                      '${slider}': ([], ['position', 'velocity', 'effort'])}
    robot = ET.parse(repo_root / 'config' / 'stickslip_rig.urdf.xacro').getroot()
    assert {j.get('name'): j.get('type') for j in robot.findall('joint')} == {
        'drive': 'prismatic', 'slider': 'prismatic'}
    controllers = yaml.safe_load(
        (repo_root / 'config' / 'stickslip_rig_controllers.yaml').read_text())
    manager = controllers['controller_manager']['ros__parameters']
    assert manager['drive_velocity_controller']['type'] == (
        'velocity_controllers/JointGroupVelocityController')
    assert manager['joint_state_broadcaster']['type'] == (
        'joint_state_broadcaster/JointStateBroadcaster')
    assert controllers['drive_velocity_controller']['ros__parameters']['joints'] == ['drive']


def test_the_log_tells_a_setpoint_once_not_each_cycle_it_is_sent_again():
    from stickslip_ros.core import Scales
    from stickslip_ros.rig.events import MotionEvent, ResetEvent
    from stickslip_ros.rig.narration import Narrator
    from stickslip_ros.rig.units import Units

    def setpoint(velocity, **info):
        return MotionEvent(tau=1.0, kind='disturbance', mode_before='stick',
                           mode_after='stick', state={}, input_topic='~/hw/joint_commands',
                           info={'type': 'setpoint', 'velocity': velocity, **info})
    narrator = Narrator(Units(Scales(1.0, 1e4, 10.0), 'dimensionless'), burst=5,
                        clock=lambda: 0.0)
    told = [narrator.lines([e]) for e in (
        setpoint(0.5), setpoint(0.5), setpoint(0.5), setpoint(0.6), setpoint(0.6),
        setpoint(0.6, requested=0.9),
        ResetEvent(tau=0.0, tau_before=5.0, mode_before='stick', mode_after='slip_forward',
                   perturbation=None, setpoint=0.0, state={}),
        setpoint(0.0))]
    assert [len(lines) for lines in told] == [1, 0, 0, 1, 0, 1, 1, 0]
    assert 'drive setpoint 0.5 ' in told[0][0][1]
    assert '(limited: 0.9 asked, beyond drive_velocity_limit)' in told[5][0][1]
