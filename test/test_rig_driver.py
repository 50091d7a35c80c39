"""
The rig node as its device's driver (stickslip_ros.ros.rig_node, stickslip_ros.rig.device).

As test_rig_node.py: the rig node and a client node on the test's context, one executor; the
device and the input process are the node's children.  The paper's rig (law II) at 50 Hz
ticks: a step advances tau by 2, stamped tau / omega0 with omega0 = 100 rad/s.
"""

import os
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from signalled_rig import gone
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from stickslip_ros.core import Parameters, simulate
from stickslip_ros.rig.events import event_records

TIMEOUT = 60.0
STATE_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class Driven:
    """A rig node and a client spun by one executor."""

    def __init__(self, context, **overrides):
        from stickslip_ros.ros.rig_node import RigNode
        overrides = {'start_paused': True, 'tick_rate': 50.0, 'units': 'dimensionless',
                     **overrides}
        self.rig = RigNode(context=context, parameter_overrides=[
            Parameter(name, value=value) for name, value in overrides.items()])
        self.client = rclpy.create_node('driver_client', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.rig)
        self.executor.add_node(self.client)
        self.joints, self.events, self.statuses = [], [], []
        c = self.client
        c.create_subscription(JointState, '/rig/joint_states', self.joints.append, STATE_QOS)
        c.create_subscription(String, '/rig/events',
                              lambda m: self.events.extend(event_records(m.data)), QOS)
        c.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: self.statuses.extend(m.status), QOS)
        self.impulse = c.create_publisher(Vector3, '/rig/disturbance/impulse', QOS)
        self.step_client = c.create_client(Trigger, '/rig/step')
        self.spin_until(lambda: self.joints and self.impulse.get_subscription_count(),
                        'discovery')

    def spin_until(self, condition, what):
        deadline = time.monotonic() + TIMEOUT
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out waiting for {what}')
            self.executor.spin_once(timeout_sec=0.05)

    def set_parameters(self, **values):
        from rclpy.parameter_client import AsyncParameterClient
        params = AsyncParameterClient(self.client, 'rig')
        assert params.wait_for_services(timeout_sec=TIMEOUT)
        future = params.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        self.spin_until(future.done, 'set_parameters')
        return future.result().results

    def call(self, srv_type, name, request):
        client = self.client.create_client(srv_type, name)
        future = client.call_async(request)
        self.spin_until(future.done, name)
        return future.result()

    def step(self):
        future = self.step_client.call_async(Trigger.Request())
        self.spin_until(future.done, 'the step')
        return future.result()

    def joint_at(self, ns):
        def found():
            return [j for j in self.joints
                    if j.header.stamp.sec * 10**9 + j.header.stamp.nanosec == ns]
        self.spin_until(found, f'joint_states stamped {ns}')
        return found()[-1]

    def destroy(self):
        self.executor.shutdown()
        self.client.destroy_node()
        self.rig.destroy_node()


@pytest.fixture
def driven(rclpy_context):
    made = Driven(rclpy_context)
    yield made
    made.destroy()


def test_foxglove_gets_the_bytes_dds_gets_and_a_clients_input_reaches_the_device(
        rclpy_context):
    from foxglove_client import FoxgloveClient
    from stickslip_ros.rig import messages
    driven = Driven(rclpy_context, foxglove=True, foxglove_port=0)
    client = FoxgloveClient(driven.rig.foxglove.port)
    try:
        served = len(messages.OUTPUT_TOPICS) + len(messages.INPUT_TOPICS) + 1  # + event log
        driven.spin_until(lambda: len(client.channels) == served
                          and len(client.services) == 4, 'the Foxglove advertisements')
        client.subscribe()
        assert driven.step().message == 'tau=2'
        stamp = round(2.0 * 1e9 / 100.0)
        dds = driven.joint_at(stamp)

        def on_foxglove():
            return [p for t, p in client.messages.get('/rig/joint_states', ()) if t == stamp]
        driven.spin_until(on_foxglove, 'the step on Foxglove')
        fox = deserialize_message(on_foxglove()[0], JointState)
        assert list(fox.position) == list(dds.position)
        assert list(fox.velocity) == list(dds.velocity)
        channel = client.advertise('/rig/disturbance/impulse', 'geometry_msgs/msg/Vector3')
        client.publish(channel, serialize_message(Vector3(x=0.0, y=0.25, z=0.0)))
        driven.spin_until(lambda: any(e.get('type') == 'impulse' for e in driven.events),
                          'the impulse of the client applied')
    finally:
        client.close()
        driven.destroy()


def test_a_recording_holds_every_step_and_is_finalized_at_shutdown(rclpy_context, tmp_path):
    from stickslip_ros.sessions import SessionReader
    path = tmp_path / 'device.mcap'
    driven = Driven(rclpy_context, record=True, record_path=str(path))
    try:
        driven.impulse.publish(Vector3(x=0.0, y=0.25, z=0.0))
        driven.spin_until(lambda: any(e.get('type') == 'impulse' for e in driven.events),
                          'the impulse applied')
        assert [driven.step().message for _ in range(2)] == ['tau=2', 'tau=4']
    finally:
        driven.destroy()
    with SessionReader(str(path)) as session:
        assert session.finalized
        stamps = {m.publish_time for m in session.messages('/rig/joint_states')}
        impulses = list(session.messages('/rig/disturbance/impulse'))
    assert {round(tau * 1e9 / 100.0) for tau in (2.0, 4.0)} <= stamps
    assert len(impulses) == 1 and impulses[0].message.y == 0.25


def test_the_driver_publishes_what_its_device_steps(driven):
    answers = [driven.step() for _ in range(3)]
    assert [(a.success, a.message) for a in answers] == [
        (True, 'tau=2'), (True, 'tau=4'), (True, 'tau=6')]
    run = simulate(Parameters.paper(law='II'), 6.0, dt=2.0)
    s = run.samples
    for k, tau in enumerate((2.0, 4.0, 6.0), start=1):
        msg = driven.joint_at(round(tau * 1e9 / 100.0))
        got = [msg.position[0], msg.position[1], msg.velocity[0], msg.velocity[1],
               msg.effort[1]]
        want = [s.xi1[k], s.xi2[k], s.xi1_dot[k], s.xi2_dot[k], s.contact_force[k]]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_the_device_builds_a_state_topic_only_while_it_is_read(driven):
    def read():
        return driven.rig.device.call('status').result(TIMEOUT)['read']
    assert '~/xi1' not in read() and '~/joint_states' in read()
    assert '~/events' in read() and '/diagnostics' in read()
    got = []
    sub = driven.client.create_subscription(Float64, '/rig/xi1', got.append, STATE_QOS)
    driven.spin_until(lambda: got and '~/xi1' in read(), 'xi1 read and received')
    driven.client.destroy_subscription(sub)
    driven.spin_until(lambda: '~/xi1' not in read(), 'xi1 no longer read')


def test_parameters_go_to_the_device_through_the_node_pipeline(driven, tmp_path):
    from std_srvs.srv import SetBool
    result, = driven.set_parameters(tick_rate=100.0)
    assert result.successful, result.reason
    # omega0 100 rad/s at real time, 100 ticks a second: a tick advances tau by 1
    driven.spin_until(lambda: any(e.get('kind') == 'timing' for e in driven.events),
                      'the timing event')
    timing, = [e for e in driven.events if e.get('kind') == 'timing']
    assert timing['dtau'] == 1.0
    assert driven.step().message == 'tau=1'
    refused, = driven.set_parameters(tick_rate=-5.0)
    assert not refused.successful and refused.reason
    path = tmp_path / 'switched.mcap'
    assert driven.set_parameters(record_path=str(path))[0].successful
    on = driven.call(SetBool, '/rig/record', SetBool.Request(data=True))
    assert on.success and on.message == str(path), on.message
    assert driven.step().message == 'tau=2'
    off = driven.call(SetBool, '/rig/record', SetBool.Request(data=False))
    assert off.success
    from stickslip_ros.sessions import SessionReader
    with SessionReader(str(path)) as session:
        assert session.finalized
        stamps = {m.publish_time for m in session.messages('/rig/joint_states')}
    assert round(2.0 * 1e9 / 100.0) in stamps
    reset = driven.call(Trigger, '/rig/reset', Trigger.Request())
    assert reset.success and reset.message == 'reset to tau=0; now tau=0'


def test_an_input_topic_reaches_the_device(driven):
    driven.impulse.publish(Vector3(x=0.0, y=0.25, z=0.0))
    # paused, the rig still ticks: the next tick applies it at the tau it holds
    driven.spin_until(lambda: any(e.get('type') == 'impulse' for e in driven.events),
                      'the impulse applied')
    impulse, = [e for e in driven.events if e.get('type') == 'impulse']
    assert impulse['tau'] == 0.0


def test_the_devices_death_is_said_once_and_in_diagnostics(driven, capfd):
    os.kill(driven.rig.device.pid, signal.SIGKILL)
    died = f'the rig device (pid {driven.rig.device.pid}) has ended: killed by SIGKILL'
    driven.spin_until(lambda: any(s.level == DiagnosticStatus.ERROR and s.message == died
                                  for s in driven.statuses), 'the death in /diagnostics')
    assert capfd.readouterr().err.count(died) == 1
    assert not driven.step().success


@pytest.mark.parametrize('signal_number', [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_a_signal_to_the_node_ends_its_device_and_input_process_too(signal_number):
    import re
    import subprocess
    import sys
    proc = subprocess.Popen(
        [sys.executable, '-m', 'stickslip_ros.ros.rig_main', '--ros-args', '-p',
         'tick_rate:=50.0'], stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stderr:
            found = re.search(r'device process pid (\d+), input process pid (\d+)', line)
            if found:
                break
        else:
            raise AssertionError('the rig never said it runs')
        device, inputs = int(found.group(1)), int(found.group(2))
        proc.send_signal(signal_number)
        proc.wait(TIMEOUT)
        rest = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == (-signal.SIGKILL if signal_number == signal.SIGKILL else 0), rest
    assert 'has ended' not in rest      # a stop the node asked for is no death
    deadline = time.monotonic() + TIMEOUT
    for name, pid in (('device', device), ('input process', inputs)):
        while not gone(pid):
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out waiting for the {name} (pid {pid}) to end')
            time.sleep(0.01)
