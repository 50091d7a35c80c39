"""
The rig's firmware in the device process (stickslip_ros.ros.rig_firmware): no rclpy there.

The device ticks the paper's rig (law II, omega0 = 100 rad/s, 50 Hz ticks at real time: a
tick advances tau by 100 / 50 = 2) and hands each tick's CDR bytes to this process, which
decodes them with rclpy and compares them with the batch integrator.
"""

import threading

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from stickslip_ros.core import Impulse, Parameters, Scales, simulate
from stickslip_ros.rig import link as wire
from stickslip_ros.rig.device import DeviceProcess
from stickslip_ros.rig.events import event_records
from stickslip_ros.rig.hardware import Joints
from stickslip_ros.rig.inputs import Disturb
from stickslip_ros.rig.units import Units
from stickslip_ros.ros.rig_firmware import RigConfig

PAPER = Parameters.paper(law='II')
TIMEOUT = 60.0      # hang guard: the device loads the compiled core first


@pytest.fixture
def rig():
    ticks, changed = [], threading.Condition()

    def on_item(kind, body):
        if kind == wire.TICK:
            with changed:
                ticks.append(body)
                changed.notify_all()
    units = Units(Scales(1.0, 1e4, 10.0), 'dimensionless')
    config = RigConfig(PAPER, 2.0, 50.0, units, Joints(), {'paused': True})
    device = DeviceProcess('stickslip_ros.ros.rig_firmware:firmware', config, on_item)
    device.call('start')        # the rig's firmware ticks once told
    device.ticks, device.changed = ticks, changed
    yield device
    device.stop()


def joint_states_at(rig, tau):
    """Wait for the tick item of ``tau`` and return its decoded ~/joint_states."""
    def found():
        return [b for _, t, b, _, _ in rig.ticks if t == tau and any(
            name == '~/joint_states' for name, _ in b)]
    with rig.changed:
        if not rig.changed.wait_for(found, TIMEOUT):
            raise AssertionError(f'timed out waiting for the tick at tau={tau}')
        data, = [d for name, d in found()[-1] if name == '~/joint_states']
    return deserialize_message(data, JointState)


def test_the_device_ticks_the_paper_rig_without_rclpy(rig):
    assert rig.wait_ready(TIMEOUT)['rclpy_imported'] is False
    rig.call('read', None).result(TIMEOUT)
    answers = [rig.call('step').result(TIMEOUT) for _ in range(3)]
    assert answers == [(True, 2.0), (True, 4.0), (True, 6.0)]
    run = simulate(PAPER, 6.0, dt=2.0)
    for k, tau in enumerate((2.0, 4.0, 6.0), start=1):
        msg = joint_states_at(rig, tau)
        got = [msg.position[0], msg.position[1], msg.velocity[0], msg.velocity[1],
               msg.effort[1]]
        s = run.samples
        want = [s.xi1[k], s.xi2[k], s.xi1_dot[k], s.xi2_dot[k], s.contact_force[k]]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert rig.call('step').result(TIMEOUT) == (True, 8.0)
    assert rig.call('pause', False).result(TIMEOUT)[0]
    assert rig.call('step').result(TIMEOUT)[0] is False      # refused while running


def test_an_input_sent_before_a_step_is_applied_by_that_step(rig):
    rig.wait_ready(TIMEOUT)
    rig.call('read', ['~/events']).result(TIMEOUT)
    rig.submit([Disturb(Impulse(d_xi2_dot=0.25))])
    assert rig.call('step').result(TIMEOUT) == (True, 2.0)
    with rig.changed:      # the step's answer comes after its tick's items
        records = [r for _, _, body, _, _ in rig.ticks for name, data in body
                   if name == '~/events'
                   for r in event_records(deserialize_message(data, String).data)]
    impulses = [r for r in records if r.get('type') == 'impulse']
    assert [r['tau'] for r in impulses] == [0.0], records
