"""
The drive's actuator limits on the node (stickslip_ros.rig.limits), switched at run time.

A setpoint from a topic beyond ``drive_velocity_limit`` is limited to it, its event saying what
was asked for; the parameters that set a velocity are refused beyond it.  The drive ramps at
exactly |a|, so an ``a`` beyond ``drive_acceleration_limit`` is refused, as is a limit below
|a|.  Every change of a limit is a ``drive_limits`` event, and a session re-simulates.
"""

import math

import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from stickslip_ros.ros.rig_node import StartupError

A = -0.01        # the ramp: 0.01 per tau, 0.02 a tick (2 tau a tick at 50 Hz)


def limit_events(rig):
    return [e for e in rig.events if e['kind'] == 'drive_limits']


def setpoints(rig):
    return [e for e in rig.events if e['kind'] == 'disturbance' and e.get('type') == 'setpoint']


def test_a_setpoint_beyond_the_velocity_limit_is_limited_and_its_event_says_so(make_rig):
    rig = make_rig(a=A, v=0.4)
    assert rig.set_parameters(drive_velocity_limit=0.5)[0].successful
    rig.spin_until(lambda: limit_events(rig), what='the drive_limits event')
    assert limit_events(rig)[0]['velocity_limit'] == 0.5
    assert limit_events(rig)[0]['acceleration_limit'] == 0.0
    rig.pub_setpoint.publish(Float64(data=0.8))
    rig.spin_until(lambda: setpoints(rig), what='the setpoint applied')
    event = setpoints(rig)[0]
    assert (event['velocity'], event['requested']) == (0.5, 0.8)
    rig.spin_until(lambda: rig.get_parameters('setpoint') == {'setpoint': 0.5},
                   what='setpoint showing the limited value')
    # from 0.4 to 0.5 at 0.01 per tau: 10 tau, 5 ticks; held there
    rig.step(6)
    rig.wait_float('drive_velocity', 0.5, abs=1e-12)
    # ros2_control's command too
    hw = rig.client.create_publisher(JointState, '/rig/hw/joint_commands', 1)
    rig.spin_until(lambda: hw.get_subscription_count() > 0, what='discovery')
    hw.publish(JointState(name=['drive', 'slider'], velocity=[-2.0]))
    rig.spin_until(lambda: len(setpoints(rig)) == 2, what='the command applied')
    event = setpoints(rig)[1]
    assert (event['velocity'], event['requested']) == (-0.5, -2.0)
    assert event['input_topic'] == '~/hw/joint_commands'
    rig.step(3)
    rig.wait_float('drive_velocity', 0.5 - 3 * 0.02, abs=1e-12)
    # a parameter that sets a velocity is refused beyond the limit, as is a limit below it
    result, = rig.set_parameters(setpoint=0.8)
    assert not result.successful
    assert result.reason.startswith('setpoint = 0.8 is beyond drive_velocity_limit = 0.5')
    result, = rig.set_parameters(drive_velocity_limit=0.3)
    assert not result.successful
    assert result.reason.startswith('setpoint = -0.5 is beyond drive_velocity_limit = 0.3')
    assert rig.get_parameters('drive_velocity_limit', 'setpoint') == {
        'drive_velocity_limit': 0.5, 'setpoint': -0.5}
    assert len(limit_events(rig)) == 1


def test_an_a_beyond_the_acceleration_limit_is_refused(make_rig):
    rig = make_rig(a=A)
    result, = rig.set_parameters(drive_acceleration_limit=0.005)
    assert not result.successful
    assert result.reason.startswith('a = -0.01 is beyond drive_acceleration_limit = 0.005: the '
                                    'drive ramps at exactly |a|')
    assert rig.set_parameters(drive_acceleration_limit=0.02)[0].successful
    rig.spin_until(lambda: limit_events(rig), what='the drive_limits event')
    assert limit_events(rig)[0]['acceleration_limit'] == 0.02
    result, = rig.set_parameters(a=-0.05)
    assert not result.successful and 'beyond drive_acceleration_limit = 0.02' in result.reason
    assert rig.set_parameters(a=-0.015)[0].successful
    assert rig.get_parameters('a', 'drive_acceleration_limit') == {
        'a': -0.015, 'drive_acceleration_limit': 0.02}


def test_a_rig_does_not_start_with_its_drive_beyond_a_limit(make_rig):
    # the paper's v = 0.3 pi = 0.942...
    with pytest.raises(StartupError, match=r'^v = 0\.94\d+ is beyond drive_velocity_limit = '
                                           r'0\.5'):
        make_rig(drive_velocity_limit=0.5)


def test_a_session_with_limited_setpoints_resimulates_exactly(make_rig, tmp_path):
    from stickslip_ros.sessions.resim import resimulate
    path = tmp_path / 'limits.mcap'
    rig = make_rig(a=A, v=0.4, drive_velocity_limit=0.6, record=True, record_path=str(path))
    rig.step(2)
    for velocity in (0.9, -math.pi, 0.2):
        count = len(setpoints(rig)) + 1
        rig.pub_setpoint.publish(Float64(data=velocity))
        rig.spin_until(lambda: len(setpoints(rig)) == count, what='the setpoint applied')
        rig.step(3)
    assert rig.set_parameters(drive_velocity_limit=0.0)[0].successful
    rig.pub_setpoint.publish(Float64(data=0.9))
    rig.spin_until(lambda: len(setpoints(rig)) == 4, what='the setpoint applied')
    rig.step(3)
    rig.destroy()
    assert [e.get('requested') for e in setpoints(rig)] == [0.9, -math.pi, None, None]
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.inputs_recorded == report.inputs_matched == 4
    assert report.actions == {'setpoint': 4, 'drive_limits': 1}
